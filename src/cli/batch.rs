//! `ratbrdf batch MANIFEST.toml -o OUTDIR [--shard i/n|auto]`, `ratbrdf batch
//! status OUTDIR`, `ratbrdf batch merge OUTDIR [--pack P]`: a material
//! database fitted job by job, in shards (see `ratbrdf::batch`).

use indicatif::{ProgressBar, ProgressStyle};
use ratbrdf::batch::{
    merge, plan, run_batch, status, status_csv, status_markdown, BatchEvent, BatchProgress, BatchSettings, BatchStatus,
    JobOutcome, JobState, Shard,
};
use ratbrdf::{ChannelStatus, Progress, ProgressEvent};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `ratbrdf batch`.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true, arg_required_else_help = true)]
pub struct Args {
    #[command(subcommand)]
    sub: Option<Sub>,
    /// Batch manifest (TOML: [defaults] and one [[material]] table per material; docs/cluster.md).
    #[arg(required = true)]
    manifest: Option<PathBuf>,
    /// Output folder (created if missing): jobs/<key>/ per job, plans/ per shard.
    #[arg(short, long, required = true)]
    output: Option<PathBuf>,
    /// Run shard i of n (0-based, e.g. 1/3), or `auto`: the Slurm array
    /// (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) or Kubernetes Indexed Job
    /// (JOB_COMPLETION_INDEX, RATBRDF_SHARD_COUNT) variables.
    #[arg(long, default_value = "0/1")]
    shard: String,
    /// Worker threads of each fit (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Run again the jobs that are already done.
    #[arg(long)]
    force: bool,
    /// Run again the jobs that ended undecided or at their time limit (outcomes that depend on
    /// the machine's speed; by default they are results, and a rerun keeps them).
    #[arg(long)]
    redo_unfinished: bool,
    /// No progress output.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Print the table of every job of OUTDIR's newest plan (Markdown, or CSV).
    Status {
        /// Output folder of `ratbrdf batch`.
        dir: PathBuf,
        /// CSV instead of Markdown.
        #[arg(long)]
        csv: bool,
        /// Leave out the wall-time column (tables of the same plan then compare byte for byte).
        #[arg(long)]
        no_times: bool,
    },
    /// Write OUTDIR/table.csv and OUTDIR/table.md, and a pack of the fitted models if asked.
    Merge {
        /// Output folder of `ratbrdf batch`.
        dir: PathBuf,
        /// Also write a scene pack (.rbpack) of the fitted models: one material per material
        /// and settings, its fitted channels joined.
        #[arg(long)]
        pack: Option<PathBuf>,
        /// Leave out the wall-time column.
        #[arg(long)]
        no_times: bool,
    },
}

/// Runs `ratbrdf batch`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    match &a.sub {
        Some(Sub::Status { dir, csv, no_times }) => {
            let s = status(dir)?;
            if *csv {
                out_part!("{}", status_csv(&s, !no_times));
            } else {
                out_part!("{}", status_markdown(&s, !no_times));
            }
            summary(&s);
            Ok(ExitCode::SUCCESS)
        }
        Some(Sub::Merge { dir, pack, no_times }) => {
            if let Some(p) = pack {
                ratbrdf::io::check_outputs(&[], &[p])?;
                if p.extension().and_then(|e| e.to_str()) != Some("rbpack") {
                    return Err(ratbrdf::Error::Settings(format!("{}: name the pack .rbpack", p.display())));
                }
            }
            let m = merge(dir, pack.as_deref(), !no_times)?;
            out_part!("{}", status_markdown(&m.status, !no_times));
            summary(&m.status);
            out!("wrote {} and {}", m.tables[0].display(), m.tables[1].display());
            if let Some((p, entries)) = &m.pack {
                out!("wrote {} ({} materials)", p.display(), entries.len());
                for e in entries {
                    out!("  {}: channels {}", e.name, e.channels.join(", "));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        None => run_jobs(a),
    }
}

fn summary(s: &BatchStatus) {
    note!(
        "{} jobs: {} fitted, {} no fit, {} undecided, {} time limit, {} failed, {} pending (plan {}, shards seen: {})",
        s.rows.len(),
        s.count("fitted"),
        s.count("no fit"),
        s.count("undecided"),
        s.count("time limit"),
        s.count("failed"),
        s.count("pending"),
        s.plan_hash.get(..12).unwrap_or(""),
        s.shards_seen.iter().map(|x| format!("{}/{}", x.index, x.count)).collect::<Vec<_>>().join(" "),
    );
    if s.older_plans > 0 {
        note!("note: {} plan file(s) of other (older) plans not shown", s.older_plans);
    }
    if !s.conflicting_plans.is_empty() {
        note!(
            "warning: {} shard plan file(s) for the same shard count planned other jobs: some jobs may have run twice \
             or not at all; run every shard again with the same manifest and files",
            s.conflicting_plans.len()
        );
    }
    for p in &s.unreadable_plans {
        note!("warning: {}: not a plan file of this version; skipped", p.display());
    }
}

fn run_jobs(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    let (Some(manifest), Some(out)) = (&a.manifest, &a.output) else {
        return Err(ratbrdf::Error::Settings("batch: give a MANIFEST and -o OUTDIR".into()));
    };
    let shard = Shard::parse(&a.shard, &|k| std::env::var(k).ok())?;
    let settings = BatchSettings { shard, threads: a.threads, force: a.force, redo_unfinished: a.redo_unfinished };
    settings.validate()?;
    if out.exists() && !out.is_dir() {
        return Err(ratbrdf::Error::Settings(format!("{}: the output is not a folder", out.display())));
    }
    let p = plan(manifest)?;
    std::fs::create_dir_all(out).map_err(|e| ratbrdf::Error::Io { path: out.clone(), source: e })?;
    let lines = !a.quiet && !std::io::stderr().is_terminal();
    let bar = if a.quiet || lines { ProgressBar::hidden() } else { ProgressBar::new(0) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} jobs  {msg}")
            .expect("static template"),
    );
    let show = Show { bar: bar.clone(), lines, quiet: a.quiet, shard, start: Instant::now() };
    let report = run_batch(&p, out, &settings, &show, &FitMessage(bar.clone()))?;
    bar.finish_and_clear();
    if !report.conflicts.is_empty() {
        note!(
            "warning: plans/ holds {} plan file(s) of another plan for {} shards ({}): the shards planned different jobs \
             (an edited manifest, or data files that changed or that a node could not read), so some jobs may have run \
             twice or not at all; run every shard again with the same manifest and files",
            report.conflicts.len(),
            shard.count,
            report.conflicts.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        );
    }
    if !a.quiet {
        note!(
            "shard {}/{}: {} jobs: {} run, {} skipped (done), {} failed; {} of the plan's {} jobs failed while planning",
            shard.index,
            shard.count,
            report.jobs.len(),
            report.ran(),
            report.skipped(),
            report.failed(),
            report.plan_failures,
            p.jobs.len()
        );
    }
    // A failed job (bad data, settings it cannot take, I/O) is exit status 1;
    // numerical outcomes (no fit, undecided, time limit) are results.
    Ok(if report.failed() + report.plan_failures > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

/// The job bar, or one line per finished job when stderr is not a terminal.
struct Show {
    bar: ProgressBar,
    lines: bool,
    quiet: bool,
    shard: Shard,
    start: Instant,
}

impl BatchProgress for Show {
    fn event(&self, e: BatchEvent<'_>) {
        match e {
            BatchEvent::Planned { total, mine } => {
                self.bar.set_length(mine as u64);
                if !self.quiet {
                    note!(
                        "[shard {}/{}] {mine} of the plan's {total} jobs are this shard's",
                        self.shard.index,
                        self.shard.count
                    );
                }
            }
            BatchEvent::Started { job, .. } => {
                self.bar.set_message(format!("{} {} {}", job.material, job.channel_name, job.label));
            }
            BatchEvent::Finished { job, outcome, done, of } => {
                self.bar.set_position(done as u64);
                let what = match outcome {
                    JobOutcome::Skipped(r) => format!("skipped (done: {})", word(r.status, r.coeffs)),
                    JobOutcome::Done(r) => {
                        let mut s = word(r.status, r.coeffs);
                        if let (Some(l2), Some(li)) = (r.l2, r.linf) {
                            s += &format!(" L2 {l2:.4} Linf {li:.4}");
                        }
                        s + &format!(" in {:.1} s", r.seconds)
                    }
                    JobOutcome::Failed(m) => format!("FAILED: {m}"),
                };
                let line = format!(
                    "[shard {}/{} {:7.1} s] job {done}/{of}  {} {} {}  {what}  [{}]",
                    self.shard.index,
                    self.shard.count,
                    self.start.elapsed().as_secs_f64(),
                    job.material,
                    job.channel_name,
                    job.label,
                    job.key.get(..12).unwrap_or("")
                );
                if self.lines {
                    note!("{line}");
                } else if !self.quiet {
                    self.bar.println(line);
                }
            }
        }
    }
}

/// The status column's word, with N for a fit.
fn word(s: ChannelStatus, n: Option<usize>) -> String {
    let w = JobState::from(s).word();
    match n {
        Some(n) if s == ChannelStatus::Fitted => format!("{w} N = {n}"),
        _ => w.to_string(),
    }
}

/// The size being tried, as the job bar's message (nothing in log mode).
struct FitMessage(ProgressBar);

impl Progress for FitMessage {
    fn event(&self, e: ProgressEvent) {
        if let ProgressEvent::SizeStarted { n, dt, .. } = e {
            let m = self.0.message();
            let head = m.split("  N = ").next().unwrap_or("").to_string();
            self.0.set_message(format!("{head}  N = {n}, dt = {dt:.4}"));
        }
    }
}
