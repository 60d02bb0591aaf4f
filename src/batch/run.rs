//! Running a shard of a plan: the jobs the assignment gives it, in plan
//! order, one fit at a time (each fit uses the thread pool), skipping the
//! jobs already done.

use super::plan::{assign, file_sha256, Job, Plan, Shard, MAX_SHARDS};
use super::store::{
    begin_job, check_done, conflicting_plans, fail_job, finish_job, write_plan, DoneRecord, DONE_FORMAT, DONE_VERSION,
};
use crate::data::{read_data_with, Dataset};
use crate::error::{Error, Result};
use crate::fit::{fit, ChannelStatus, FitReport, Progress};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Settings of a batch run.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct BatchSettings {
    /// The shard to run. Default: 0 of 1 (everything).
    pub shard: Shard,
    /// Worker threads of each fit (0 = all cores). Default: 0.
    pub threads: usize,
    /// Run again the jobs that are already done. Default: false.
    pub force: bool,
    /// Run again the jobs that ended undecided or at their time limit
    /// (outcomes that depend on the machine's speed). Default: false.
    pub redo_unfinished: bool,
}

impl BatchSettings {
    /// Checks the shard.
    pub fn validate(&self) -> Result<()> {
        if self.shard.count == 0 || self.shard.count > MAX_SHARDS || self.shard.index >= self.shard.count {
            return Err(Error::Settings(format!(
                "shard {}/{}: the count must be 1 to {MAX_SHARDS} and the index below it",
                self.shard.index, self.shard.count
            )));
        }
        Ok(())
    }
}

/// What happened to one job of the shard.
#[derive(Clone, Debug, PartialEq)]
pub enum JobOutcome {
    /// Already done: its record.
    Skipped(DoneRecord),
    /// Run now: its record.
    Done(DoneRecord),
    /// Ended with an error (also in its `failed.json`).
    Failed(String),
}

/// Progress of a batch, for a bar or log lines. The library never prints.
#[derive(Clone, Debug)]
pub enum BatchEvent<'a> {
    /// The shard's jobs are known.
    Planned {
        /// Jobs in the plan.
        total: usize,
        /// Distinct keys this shard owns.
        mine: usize,
    },
    /// A job starts (`done` jobs of the shard finished before it).
    Started {
        /// The job.
        job: &'a Job,
        /// Jobs of the shard finished or skipped so far.
        done: usize,
        /// Jobs of the shard.
        of: usize,
    },
    /// A job ended.
    Finished {
        /// The job.
        job: &'a Job,
        /// What happened.
        outcome: &'a JobOutcome,
        /// Jobs of the shard finished or skipped so far, this one included.
        done: usize,
        /// Jobs of the shard.
        of: usize,
    },
}

/// Receives [`BatchEvent`]s (from the thread that runs the batch).
pub trait BatchProgress {
    /// One event.
    fn event(&self, e: BatchEvent<'_>);
}

/// A [`BatchProgress`] that ignores everything.
pub struct NoBatchProgress;

impl BatchProgress for NoBatchProgress {
    fn event(&self, _: BatchEvent<'_>) {}
}

/// Report of [`run_batch`].
#[derive(Clone, Debug, PartialEq)]
pub struct BatchRunReport {
    /// The shard that ran.
    pub shard: Shard,
    /// The shard's jobs (first job of each key it owns) and their outcomes,
    /// in plan order.
    pub jobs: Vec<(usize, JobOutcome)>,
    /// Jobs of the plan that failed while planning (run by no shard;
    /// counted by shard 0 only, so that one bad file fails one task).
    pub plan_failures: usize,
    /// Plan files in the folder for the same shard count as this run but
    /// another plan, found before or after it: other shards planned other
    /// jobs (an edited manifest, or data files that changed or that another
    /// node could not read), so some jobs may run twice or not at all until
    /// every shard has run with the same manifest and files.
    pub conflicts: Vec<PathBuf>,
}

impl BatchRunReport {
    /// Jobs run now (not skipped, not failed).
    pub fn ran(&self) -> usize {
        self.jobs.iter().filter(|(_, o)| matches!(o, JobOutcome::Done(_))).count()
    }
    /// Jobs skipped as done.
    pub fn skipped(&self) -> usize {
        self.jobs.iter().filter(|(_, o)| matches!(o, JobOutcome::Skipped(_))).count()
    }
    /// Jobs that ended with an error.
    pub fn failed(&self) -> usize {
        self.jobs.iter().filter(|(_, o)| matches!(o, JobOutcome::Failed(_))).count()
    }
}

/// Runs `settings.shard` of `plan` into `out`: writes the shard's plan
/// file, then each of its jobs not already done ([`check_done`](super::check_done); the folder layout is in `docs/cluster.md`).
/// Errors: the output folder cannot be written. A job's own failure (its
/// data, its settings) is a [`JobOutcome::Failed`] and the run goes on.
pub fn run_batch(
    plan: &Plan,
    out: &Path,
    settings: &BatchSettings,
    progress: &dyn BatchProgress,
    fit_progress: &dyn Progress,
) -> Result<BatchRunReport> {
    settings.validate()?;
    let assignment = assign(plan, settings.shard.count);
    let mut conflicts = conflicting_plans(out, &plan.hash, settings.shard);
    write_plan(out, plan, settings.shard, &assignment)?;
    let mut seen = std::collections::HashSet::new();
    let mine: Vec<&Job> = plan
        .jobs
        .iter()
        .zip(&assignment)
        .filter(|(j, s)| **s == Some(settings.shard.index) && seen.insert(j.key.as_str()))
        .map(|(j, _)| j)
        .collect();
    progress.event(BatchEvent::Planned { total: plan.jobs.len(), mine: mine.len() });
    let mut report = BatchRunReport {
        shard: settings.shard,
        jobs: vec![],
        plan_failures: if settings.shard.index == 0 {
            plan.jobs.iter().filter(|j| j.failure.is_some()).count()
        } else {
            0
        },
        conflicts: vec![],
    };
    // The data of the last job: consecutive jobs of a material share it.
    let mut cache: Option<(PathBuf, Dataset)> = None;
    let of = mine.len();
    for (k, job) in mine.into_iter().enumerate() {
        let unfinished = |r: &DoneRecord| matches!(r.status, ChannelStatus::Undecided | ChannelStatus::TimeLimit);
        let done = (!settings.force)
            .then(|| check_done(out, &job.key))
            .flatten()
            .filter(|r| !(settings.redo_unfinished && unfinished(r)));
        let outcome = match done {
            Some(rec) => JobOutcome::Skipped(rec),
            None => {
                progress.event(BatchEvent::Started { job, done: k, of });
                let dir = begin_job(out, job)?;
                match run_job(job, settings.threads, &mut cache, fit_progress) {
                    Ok((rec, model, rep)) => JobOutcome::Done(finish_job(&dir, rec, model.as_deref(), &rep)?),
                    Err(e) => {
                        let msg = e.to_string();
                        fail_job(&dir, &job.key, &msg)?;
                        JobOutcome::Failed(msg)
                    }
                }
            }
        };
        progress.event(BatchEvent::Finished { job, outcome: &outcome, done: k + 1, of });
        report.jobs.push((job.index, outcome));
    }
    for c in conflicting_plans(out, &plan.hash, settings.shard) {
        if !conflicts.contains(&c) {
            conflicts.push(c);
        }
    }
    conflicts.sort();
    report.conflicts = conflicts;
    Ok(report)
}

/// Fits one job: its record (hashes filled in by the store), the model's
/// bytes and the report's.
fn run_job(
    job: &Job,
    threads: usize,
    cache: &mut Option<(PathBuf, Dataset)>,
    fit_progress: &dyn Progress,
) -> Result<(DoneRecord, Option<Vec<u8>>, Vec<u8>)> {
    // The file must still be the one the key was made from, before and
    // after it is read (a file replaced during the run would otherwise be
    // fitted and filed under the old file's key).
    let unchanged = || -> Result<()> {
        if file_sha256(&job.data)? != job.data_sha256 {
            return Err(Error::Data {
                path: job.data.clone(),
                msg: "the file changed since the batch was planned: run the batch again".into(),
            });
        }
        Ok(())
    };
    if cache.as_ref().is_none_or(|(p, _)| p != &job.data) {
        *cache = None;
        unchanged()?;
        let mut d = read_data_with(&job.data, job.input_param)?;
        unchanged()?;
        // Models name their source as the manifest does, whatever the folder the batch ran from.
        d.source = PathBuf::from(&job.data_label);
        *cache = Some((job.data.clone(), d));
    }
    let all = &cache.as_ref().expect("just filled").1;
    if job.channel >= all.nout {
        return Err(Error::Data {
            path: job.data.clone(),
            msg: format!("no channel {} (the file has {}): it changed since the plan", job.channel, all.nout),
        });
    }
    let data = all.channel(job.channel);
    let mut s = job.settings.clone();
    s.threads = threads;
    let start = Instant::now();
    let mut r: FitReport = fit(&data, &s, fit_progress)?;
    let seconds = start.elapsed().as_secs_f64();
    for c in &mut r.channels {
        c.name = job.channel_name.clone();
    }
    let model = match &mut r.model {
        Some(m) => {
            for c in &mut m.channels {
                c.name = job.channel_name.clone();
            }
            Some(
                ratbrdf_eval::format::encode_binary(m)
                    .map_err(|e| Error::Encode { path: job.data.clone(), msg: e.to_string() })?,
            )
        }
        None => None,
    };
    let ch = &r.channels[0];
    let fitted = model.is_some();
    let v = r.verification.as_ref().filter(|_| fitted);
    let rec = DoneRecord {
        format: DONE_FORMAT.into(),
        version: DONE_VERSION,
        key: job.key.clone(),
        generator: format!("ratbrdf {}", env!("CARGO_PKG_VERSION")),
        status: if fitted { ChannelStatus::Fitted } else { ch.status },
        coeffs: fitted.then(|| ch.p_coeffs.len() + ch.q_coeffs.len()),
        np: fitted.then_some(ch.p_coeffs.len()),
        nq: fitted.then_some(ch.q_coeffs.len()),
        l2: v.and_then(|v| v.l2.first().copied()),
        linf: v.and_then(|v| v.linf.first().copied()),
        samples: ch.samples,
        sizes_tried: ch.sizes.iter().map(|s| s.n).max().unwrap_or(0),
        seconds,
        model_sha256: None,
        report_sha256: String::new(),
    };
    let rep =
        serde_json::to_vec_pretty(&r).map_err(|e| Error::Encode { path: job.data.clone(), msg: e.to_string() })?;
    Ok((rec, model, rep))
}
