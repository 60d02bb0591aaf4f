//! The state of a batch from its output folder: one row per job of the
//! newest plan, as CSV and Markdown, and a scene pack of the fitted models.

use super::plan::Shard;
use super::store::{
    check_done, check_failed, conflicting_plans as conflicting, job_dir, read_plans, PlannedJob, MODEL_FILE,
};
use crate::error::{Error, Result};
use crate::fit::ChannelStatus;
use crate::io::write_bytes_atomic;
use ratbrdf_eval::pack::Pack;
use ratbrdf_eval::Model;
use std::path::{Path, PathBuf};

/// What a job's files say.
#[derive(Clone, Debug, PartialEq)]
pub enum JobState {
    /// A verified model.
    Fitted,
    /// Every size up to the maximum certified infeasible.
    NoFit,
    /// No fit; some sizes undecided.
    Undecided,
    /// No fit; the time limit ended the search.
    TimeLimit,
    /// An error, with its message (planning or running).
    Failed(String),
    /// Not run yet, running, or killed.
    Pending,
}

impl From<ChannelStatus> for JobState {
    fn from(s: ChannelStatus) -> JobState {
        match s {
            ChannelStatus::Fitted => JobState::Fitted,
            ChannelStatus::NoFit => JobState::NoFit,
            ChannelStatus::Undecided => JobState::Undecided,
            ChannelStatus::TimeLimit => JobState::TimeLimit,
        }
    }
}

impl JobState {
    /// The word of the status column: `fitted`, `no fit`, `undecided`,
    /// `time limit`, `failed`, `pending`.
    pub fn word(&self) -> &'static str {
        match self {
            JobState::Fitted => "fitted",
            JobState::NoFit => "no fit",
            JobState::Undecided => "undecided",
            JobState::TimeLimit => "time limit",
            JobState::Failed(_) => "failed",
            JobState::Pending => "pending",
        }
    }
}

/// One row of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct StatusRow {
    /// The job, as the plan file records it (with its shard).
    pub job: PlannedJob,
    /// Its state.
    pub state: JobState,
    /// `np + nq`, `np`, `nq` of a fit.
    pub coeffs: Option<(usize, usize, usize)>,
    /// RMS error of a fit.
    pub l2: Option<f64>,
    /// Largest error of a fit.
    pub linf: Option<f64>,
    /// Samples fitted (0 when not run).
    pub samples: usize,
    /// Wall time of the fit, seconds.
    pub seconds: Option<f64>,
}

/// The table of a batch.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchStatus {
    /// The output folder.
    pub out: PathBuf,
    /// Hash of the plan shown.
    pub plan_hash: String,
    /// The manifest it came from.
    pub manifest: PathBuf,
    /// Shards whose plan files were found.
    pub shards_seen: Vec<Shard>,
    /// Plan files of other (older) plans, not shown.
    pub older_plans: usize,
    /// Of those, the ones for a shard count of the plan shown: shards that
    /// planned other jobs (an edited manifest, or a node that saw other
    /// files); some jobs may have run twice or not at all.
    pub conflicting_plans: Vec<PathBuf>,
    /// Plan files that did not decode.
    pub unreadable_plans: Vec<PathBuf>,
    /// One row per job, in plan order.
    pub rows: Vec<StatusRow>,
}

impl BatchStatus {
    /// Rows in a state (by [`JobState::word`]).
    pub fn count(&self, word: &str) -> usize {
        self.rows.iter().filter(|r| r.state.word() == word).count()
    }
}

/// Reads the state of every job of the newest plan in `out` (the plan whose
/// file was written last; older plans of an edited manifest are counted,
/// not shown).
pub fn status(out: &Path) -> Result<BatchStatus> {
    let (plans, unreadable) = read_plans(out)?;
    let newest = plans.iter().max_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.plan_hash.cmp(&b.0.plan_hash)));
    let Some(newest) = newest else {
        let msg = if unreadable.is_empty() {
            "no plan file: run `ratbrdf batch` first".to_string()
        } else {
            format!(
                "no plan file of this version could be read ({})",
                unreadable.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
            )
        };
        return Err(Error::Data { path: out.join("plans"), msg });
    };
    let hash = newest.0.plan_hash.clone();
    let same: Vec<_> = plans.iter().filter(|p| p.0.plan_hash == hash).collect();
    let mut shards_seen: Vec<Shard> = same.iter().map(|p| p.0.shard).collect();
    shards_seen.sort_by_key(|s| (s.count, s.index));
    shards_seen.dedup();
    let conflicting_plans = shards_seen
        .iter()
        .flat_map(|s| conflicting(out, &hash, *s))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let file = &newest.0;
    let rows = file.jobs.iter().map(|job| row(out, job)).collect();
    Ok(BatchStatus {
        out: out.into(),
        plan_hash: hash,
        manifest: file.manifest.clone(),
        shards_seen,
        older_plans: plans.len() - same.len(),
        conflicting_plans,
        unreadable_plans: unreadable,
        rows,
    })
}

fn row(out: &Path, job: &PlannedJob) -> StatusRow {
    let mut r = StatusRow {
        job: job.clone(),
        state: JobState::Pending,
        coeffs: None,
        l2: None,
        linf: None,
        samples: 0,
        seconds: None,
    };
    if let Some(f) = &job.failure {
        r.state = JobState::Failed(f.clone());
    } else if let Some(d) = check_done(out, &job.key) {
        r.state = d.status.into();
        r.coeffs = match (d.coeffs, d.np, d.nq) {
            (Some(n), Some(p), Some(q)) => Some((n, p, q)),
            _ => None,
        };
        (r.l2, r.linf, r.samples, r.seconds) = (d.l2, d.linf, d.samples, Some(d.seconds));
    } else if let Some(f) = check_failed(out, &job.key) {
        r.state = JobState::Failed(f.message);
    }
    r
}

fn num(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| format!("{v:.6}"))
}

/// The cells of a row; `times` adds the wall time.
fn cells(r: &StatusRow, times: bool) -> Vec<String> {
    let mut c = vec![
        r.job.material.clone(),
        r.job.channel_name.clone(),
        r.job.label.clone(),
        r.job.key.get(..12).unwrap_or("").to_string(),
        r.state.word().to_string(),
        r.coeffs.map_or(String::new(), |(n, _, _)| n.to_string()),
        r.coeffs.map_or(String::new(), |(_, p, q)| format!("{p}/{q}")),
        num(r.l2),
        num(r.linf),
        if r.samples > 0 { r.samples.to_string() } else { String::new() },
    ];
    if times {
        c.push(r.seconds.map_or(String::new(), |s| format!("{s:.1}")));
    }
    c.push(match &r.state {
        JobState::Failed(m) => m.clone(),
        _ => String::new(),
    });
    c
}

fn header(times: bool) -> Vec<&'static str> {
    let mut h = vec!["material", "channel", "settings", "key", "status", "N", "np/nq", "L2", "Linf", "samples"];
    if times {
        h.push("seconds");
    }
    h.push("message");
    h
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV: one row per job, in plan order. Without `times` it
/// depends only on the results, so tables of the same plan run in one go or
/// in shards are byte-identical.
pub fn status_csv(s: &BatchStatus, times: bool) -> String {
    let mut out = header(times).join(",") + "\n";
    for r in &s.rows {
        out += &(cells(r, times).iter().map(|c| csv_field(c)).collect::<Vec<_>>().join(",") + "\n");
    }
    out
}

/// The table as Markdown (see [`status_csv`]).
pub fn status_markdown(s: &BatchStatus, times: bool) -> String {
    let h = header(times);
    let mut out = format!("| {} |\n|{}\n", h.join(" | "), "---|".repeat(h.len()));
    for r in &s.rows {
        let c: Vec<String> = cells(r, times).iter().map(|c| c.replace('|', "\\|").replace('\n', " ")).collect();
        out += &format!("| {} |\n", c.join(" | "));
    }
    out
}

/// A pack entry of [`build_pack`].
#[derive(Clone, Debug, PartialEq)]
pub struct PackEntry {
    /// Material name in the pack: the material's, with `@settings` when it
    /// was fitted with several settings, and `/channel` when its channels'
    /// models could not share one model (different boxes or parametrizations).
    pub name: String,
    /// Channels it holds.
    pub channels: Vec<String>,
}

/// One pack material per material and settings, its fitted channels in plan
/// order joined into one model when they share the parametrization, basis,
/// prefactor, box and output unit (the usual case: one data file).
pub fn build_pack(s: &BatchStatus) -> Result<(Pack, Vec<PackEntry>)> {
    let fitted: Vec<&StatusRow> = s.rows.iter().filter(|r| r.state == JobState::Fitted).collect();
    // (material, settings label) -> its fitted rows and models, in plan order.
    type Group<'a> = ((String, String), Vec<(&'a StatusRow, Model)>);
    let mut groups: Vec<Group> = vec![];
    for r in fitted {
        let path = job_dir(&s.out, &r.job.key).join(MODEL_FILE);
        let model = ratbrdf_eval::load(&path)?;
        let g = (r.job.material.clone(), r.job.label.clone());
        match groups.iter_mut().find(|(k, _)| *k == g) {
            Some((_, v)) => v.push((r, model)),
            None => groups.push((g, vec![(r, model)])),
        }
    }
    let mut materials = vec![];
    let mut entries = vec![];
    for ((material, label), v) in &groups {
        let several = groups.iter().filter(|((m, _), _)| m == material).count() > 1;
        let base = if several { format!("{material}@{label}") } else { material.clone() };
        let first = &v[0].1;
        let joinable = v.iter().all(|(_, m)| {
            m.parametrization == first.parametrization
                && m.basis == first.basis
                && m.prefactor == first.prefactor
                && m.domain == first.domain
                && m.output == first.output
        });
        if joinable {
            let mut m = first.clone();
            m.channels = v.iter().flat_map(|(_, m)| m.channels.clone()).collect();
            entries
                .push(PackEntry { name: base.clone(), channels: m.channels.iter().map(|c| c.name.clone()).collect() });
            materials.push((base, m));
        } else {
            for (r, m) in v {
                let name = format!("{base}/{}", r.job.channel_name);
                entries.push(PackEntry { name: name.clone(), channels: vec![r.job.channel_name.clone()] });
                materials.push((name, m.clone()));
            }
        }
    }
    let pack = Pack::new(materials).map_err(|e| Error::Data { path: s.out.clone(), msg: e.to_string() })?;
    Ok((pack, entries))
}

/// What [`merge`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeReport {
    /// The table.
    pub status: BatchStatus,
    /// `table.csv` and `table.md` in the output folder.
    pub tables: [PathBuf; 2],
    /// The pack and its entries, when asked for.
    pub pack: Option<(PathBuf, Vec<PackEntry>)>,
}

/// Writes `OUTDIR/table.csv` and `OUTDIR/table.md` (with times unless
/// `!times`) and, if `pack` is given, a scene pack of the fitted models.
pub fn merge(out: &Path, pack: Option<&Path>, times: bool) -> Result<MergeReport> {
    let status = status(out)?;
    let tables = [out.join("table.csv"), out.join("table.md")];
    // The tables first: a pack that cannot be built (two names alike) leaves them written.
    write_bytes_atomic(&tables[0], status_csv(&status, times).as_bytes())?;
    write_bytes_atomic(&tables[1], status_markdown(&status, times).as_bytes())?;
    let packed = match pack {
        Some(p) => {
            let (pk, entries) = build_pack(&status)?;
            let bytes =
                ratbrdf_eval::pack::encode(&pk).map_err(|e| Error::Encode { path: p.into(), msg: e.to_string() })?;
            write_bytes_atomic(p, &bytes)?;
            Some((p.to_path_buf(), entries))
        }
        None => None,
    };
    Ok(MergeReport { status, tables, pack: packed })
}
