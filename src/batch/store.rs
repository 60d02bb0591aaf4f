//! The output folder of a batch: one folder per job key, written so that a
//! killed job leaves nothing that counts as done.
//!
//! ```text
//! OUTDIR/
//! ├── plans/<plan hash>-shard-<i>-of-<n>.json   the whole plan, one file per shard that ran
//! └── jobs/<key>/
//!     ├── model.rbrdf     the fitted model (fitted jobs only)
//!     ├── report.json     the fit report (FitReport as JSON)
//!     ├── done.json       written last: the job's outcome and the SHA-256 of the two files above
//!     └── failed.json     a job that ended with an error (bad data, I/O); the next run retries it
//! ```
//!
//! Every file is written atomically ([`crate::io::write_bytes_atomic`]).
//! A job counts as done when `done.json` decodes, names the job's key, and
//! the model and report files it lists exist with the recorded hashes (the
//! model also decodes). A job killed before `done.json` is written, or whose
//! files were changed since, is run again; before a job runs, its old
//! `done.json` is removed, so that a job killed while redoing it does not
//! count as done from its previous run.

use super::plan::{sha256, Job, Plan, Shard};
use crate::error::{Error, Result};
use crate::fit::ChannelStatus;
use crate::io::write_bytes_atomic;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `format` tag of `done.json`.
pub const DONE_FORMAT: &str = "ratbrdf-batch-job";
/// Version of `done.json`.
pub const DONE_VERSION: u32 = 1;
/// `format` tag of the plan files.
pub const PLAN_FORMAT: &str = "ratbrdf-batch-plan";
/// Version of the plan files.
pub const PLAN_VERSION: u32 = 1;
/// Model file of a job.
pub const MODEL_FILE: &str = "model.rbrdf";
/// Report file of a job.
pub const REPORT_FILE: &str = "report.json";
/// Done marker of a job.
pub const DONE_FILE: &str = "done.json";
/// Failure record of a job.
pub const FAILED_FILE: &str = "failed.json";
/// Largest record or plan file read back (bytes): a bound on what a
/// damaged output folder can make the reader allocate.
pub const MAX_RECORD_BYTES: u64 = 256 << 20;

/// The outcome of a finished job (`done.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DoneRecord {
    /// [`DONE_FORMAT`].
    pub format: String,
    /// [`DONE_VERSION`].
    pub version: u32,
    /// The job's key.
    pub key: String,
    /// ratbrdf version that ran it.
    pub generator: String,
    /// Channel outcome.
    pub status: ChannelStatus,
    /// Coefficient count `np + nq` of the fit.
    pub coeffs: Option<usize>,
    /// Numerator coefficients.
    pub np: Option<usize>,
    /// Denominator coefficients.
    pub nq: Option<usize>,
    /// RMS error over the fitted samples (verification).
    pub l2: Option<f64>,
    /// Largest error over the fitted samples (verification).
    pub linf: Option<f64>,
    /// Samples fitted (after the selection).
    pub samples: usize,
    /// Largest size tried and certified infeasible, or undecided, when no fit.
    pub sizes_tried: usize,
    /// Wall time of the fit, seconds.
    pub seconds: f64,
    /// SHA-256 of `model.rbrdf` (fitted jobs).
    pub model_sha256: Option<String>,
    /// SHA-256 of `report.json`.
    pub report_sha256: String,
}

/// A job that ended with an error (`failed.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedRecord {
    /// [`DONE_FORMAT`].
    pub format: String,
    /// The job's key.
    pub key: String,
    /// The error.
    pub message: String,
}

/// One job as a plan file records it: what `batch status` shows (the
/// settings are in the job's `report.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedJob {
    /// Position in the plan.
    pub index: usize,
    /// Material name.
    pub material: String,
    /// Data file as the manifest names it.
    pub data_label: String,
    /// Channel name.
    pub channel_name: String,
    /// Short description of the settings.
    pub label: String,
    /// The job's key (empty for a job that failed while planning).
    pub key: String,
    /// Why the job cannot run, found while planning.
    pub failure: Option<String>,
    /// Its shard (`None`: failed while planning).
    pub shard: Option<usize>,
}

/// A plan file: the whole plan as one shard saw it, with the assignment
/// (compact JSON, a few hundred bytes per job).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanFile {
    /// [`PLAN_FORMAT`].
    pub format: String,
    /// [`PLAN_VERSION`].
    pub version: u32,
    /// The shard that wrote it.
    pub shard: Shard,
    /// The plan's hash ([`Plan::hash`]).
    pub plan_hash: String,
    /// The manifest.
    pub manifest: PathBuf,
    /// The jobs in plan order.
    pub jobs: Vec<PlannedJob>,
}

/// Folder of a job's files.
pub fn job_dir(out: &Path, key: &str) -> PathBuf {
    out.join("jobs").join(key)
}

/// Path of a shard's plan file.
pub fn plan_path(out: &Path, hash: &str, shard: Shard) -> PathBuf {
    out.join("plans").join(format!("{hash}-shard-{}-of-{}.json", shard.index, shard.count))
}

fn mkdir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))
}

/// Reads a file of at most [`MAX_RECORD_BYTES`].
fn read_bounded(p: &Path) -> Option<Vec<u8>> {
    let meta = std::fs::metadata(p).ok()?;
    if !meta.is_file() || meta.len() > MAX_RECORD_BYTES {
        return None;
    }
    std::fs::read(p).ok()
}

/// Writes a shard's plan file.
pub fn write_plan(out: &Path, plan: &Plan, shard: Shard, assignment: &[Option<usize>]) -> Result<()> {
    let dir = out.join("plans");
    mkdir(&dir)?;
    let f = PlanFile {
        format: PLAN_FORMAT.into(),
        version: PLAN_VERSION,
        shard,
        plan_hash: plan.hash.clone(),
        manifest: plan.manifest.clone(),
        jobs: plan
            .jobs
            .iter()
            .zip(assignment)
            .map(|(j, s)| PlannedJob {
                index: j.index,
                material: j.material.clone(),
                data_label: j.data_label.clone(),
                channel_name: j.channel_name.clone(),
                label: j.label.clone(),
                key: j.key.clone(),
                failure: j.failure.clone(),
                shard: *s,
            })
            .collect(),
    };
    let path = plan_path(out, &plan.hash, shard);
    let json = serde_json::to_vec(&f).map_err(|e| Error::Encode { path: path.clone(), msg: e.to_string() })?;
    write_bytes_atomic(&path, &json)
}

/// The `(hash, shard)` a plan file's name holds (`<hash>-shard-<i>-of-<n>.json`).
fn parse_plan_name(name: &str) -> Option<(String, Shard)> {
    let stem = name.strip_suffix(".json")?;
    let (hash, rest) = stem.split_once("-shard-")?;
    let (i, n) = rest.split_once("-of-")?;
    Some((hash.to_string(), Shard { index: i.parse().ok()?, count: n.parse().ok()? }))
}

/// Plan files in `out` for the same shard count as `shard` but another plan
/// than `hash`: shards that planned other jobs (see
/// [`super::BatchRunReport::conflicts`]). From the file names only.
pub fn conflicting_plans(out: &Path, hash: &str, shard: Shard) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(out.join("plans")) else { return vec![] };
    let mut v: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| {
            e.file_name().to_str().and_then(parse_plan_name).is_some_and(|(h, s)| h != hash && s.count == shard.count)
        })
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}

/// A plan file and its modification time.
pub type DatedPlan = (PlanFile, std::time::SystemTime);

/// Every plan file in `out`, each with its modification time; files that do
/// not decode are skipped (named in the second list).
pub fn read_plans(out: &Path) -> Result<(Vec<DatedPlan>, Vec<PathBuf>)> {
    let dir = out.join("plans");
    if !dir.is_dir() {
        return Err(Error::Data {
            path: out.into(),
            msg: "not the output folder of `ratbrdf batch` (no plans/ folder in it)".into(),
        });
    }
    let entries = std::fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))?;
    let (mut good, mut bad) = (vec![], vec![]);
    let mut paths: Vec<PathBuf> =
        entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "json")).collect();
    paths.sort();
    for p in paths {
        let decoded = read_bounded(&p)
            .and_then(|b| serde_json::from_slice::<PlanFile>(&b).ok())
            .filter(|f| f.format == PLAN_FORMAT && f.version == PLAN_VERSION);
        match decoded {
            Some(f) => {
                let t = std::fs::metadata(&p).and_then(|m| m.modified()).unwrap_or(std::time::UNIX_EPOCH);
                good.push((f, t));
            }
            None => bad.push(p),
        }
    }
    Ok((good, bad))
}

/// The job's `done.json` if the job is done: see the module docs.
pub fn check_done(out: &Path, key: &str) -> Option<DoneRecord> {
    let dir = job_dir(out, key);
    let rec: DoneRecord = serde_json::from_slice(&read_bounded(&dir.join(DONE_FILE))?).ok()?;
    if rec.format != DONE_FORMAT || rec.version != DONE_VERSION || rec.key != key {
        return None;
    }
    if sha256(&read_bounded(&dir.join(REPORT_FILE))?) != rec.report_sha256 {
        return None;
    }
    match (&rec.model_sha256, rec.status) {
        (Some(h), ChannelStatus::Fitted) => {
            let bytes = read_bounded(&dir.join(MODEL_FILE))?;
            if &sha256(&bytes) != h || ratbrdf_eval::format::decode(&bytes).is_err() {
                return None;
            }
        }
        (None, ChannelStatus::Fitted) | (Some(_), _) => return None,
        (None, _) => {}
    }
    Some(rec)
}

/// The job's `failed.json`, if any.
pub fn check_failed(out: &Path, key: &str) -> Option<FailedRecord> {
    serde_json::from_slice(&read_bounded(&job_dir(out, key).join(FAILED_FILE))?).ok()
}

/// Removes a job's markers before it runs (see the module docs) and creates
/// its folder.
pub fn begin_job(out: &Path, job: &Job) -> Result<PathBuf> {
    let dir = job_dir(out, &job.key);
    mkdir(&dir)?;
    crate::io::sweep_stale_temp_files(&dir);
    for f in [DONE_FILE, FAILED_FILE] {
        match std::fs::remove_file(dir.join(f)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(Error::io(dir.join(f), e)),
            _ => {}
        }
    }
    Ok(dir)
}

/// Writes a finished job: model (if any), report, then `done.json`.
pub fn finish_job(dir: &Path, mut rec: DoneRecord, model: Option<&[u8]>, report: &[u8]) -> Result<DoneRecord> {
    if let Some(m) = model {
        write_bytes_atomic(&dir.join(MODEL_FILE), m)?;
        rec.model_sha256 = Some(sha256(m));
    } else {
        // A model left from an earlier run with other results is not this job's.
        let _ = std::fs::remove_file(dir.join(MODEL_FILE));
        rec.model_sha256 = None;
    }
    write_bytes_atomic(&dir.join(REPORT_FILE), report)?;
    rec.report_sha256 = sha256(report);
    let json =
        serde_json::to_vec_pretty(&rec).map_err(|e| Error::Encode { path: dir.join(DONE_FILE), msg: e.to_string() })?;
    write_bytes_atomic(&dir.join(DONE_FILE), &json)?;
    Ok(rec)
}

/// Writes a job's failure record.
pub fn fail_job(dir: &Path, key: &str, message: &str) -> Result<()> {
    let rec = FailedRecord { format: DONE_FORMAT.into(), key: key.into(), message: message.into() };
    let json = serde_json::to_vec_pretty(&rec)
        .map_err(|e| Error::Encode { path: dir.join(FAILED_FILE), msg: e.to_string() })?;
    write_bytes_atomic(&dir.join(FAILED_FILE), &json)
}
