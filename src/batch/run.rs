//! Running a shard of a plan: the jobs the assignment gives it, in plan
//! order, one fit at a time (each fit uses the thread pool), skipping the
//! jobs already done.

use super::plan::{assign, Job, Plan, Shard};
use super::store::{begin_job, check_done, fail_job, finish_job, write_plan, DoneRecord, DONE_FORMAT, DONE_VERSION};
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
    /// Run the jobs that are done again. Default: false.
    pub force: bool,
}

impl BatchSettings {
    /// Checks the shard.
    pub fn validate(&self) -> Result<()> {
        if self.shard.count == 0 || self.shard.index >= self.shard.count {
            return Err(Error::Settings(format!(
                "shard {}/{}: the index must be below the count",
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
    /// Jobs of the plan that failed while planning (run by no shard).
    pub plan_failures: usize,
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
        plan_failures: plan.jobs.iter().filter(|j| j.failure.is_some()).count(),
    };
    // The data of the last job: consecutive jobs of a material share it.
    let mut cache: Option<(PathBuf, Dataset)> = None;
    let of = mine.len();
    for (k, job) in mine.into_iter().enumerate() {
        let outcome = match (!settings.force).then(|| check_done(out, &job.key)).flatten() {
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
    if cache.as_ref().is_none_or(|(p, _)| p != &job.data) {
        *cache = None;
        let mut d = read_data_with(&job.data, job.input_param)?;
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
