//! Whole material databases (`ratbrdf batch`): a TOML manifest of materials
//! expanded into jobs (material x channel x settings), each job's outputs
//! stored under a content-addressed key, jobs split into shards for Slurm job
//! arrays and Kubernetes Indexed Jobs, and a table and scene pack of the
//! results. `docs/cluster.md` has the scheduler scripts.
//!
//! ```no_run
//! use ratbrdf::batch::{plan, run_batch, status, status_markdown, BatchSettings, NoBatchProgress, Shard};
//! use ratbrdf::NoProgress;
//! use std::path::Path;
//! let p = plan(Path::new("materials.toml"))?;
//! let settings = BatchSettings { shard: Shard { index: 0, count: 2 }, ..BatchSettings::default() };
//! let run = run_batch(&p, Path::new("out"), &settings, &NoBatchProgress, &NoProgress)?;
//! println!("{} run, {} skipped", run.ran(), run.skipped());
//! print!("{}", status_markdown(&status(Path::new("out"))?, true));
//! # Ok::<(), ratbrdf::Error>(())
//! ```
//!
//! | file | contents |
//! |---|---|
//! | `manifest.rs` | `BatchManifest`, `JobOptions` (the keys of `[defaults]` and `[[material]]`), `parse_manifest`, `read_manifest` |
//! | `plan.rs` | `Job`, `Plan`, `plan` (expansion, keys, costs), `job_key`, `assign` (shards), `Shard` (`i/n`, Slurm and Kubernetes variables) |
//! | `store.rs` | the output folder: job folders, `DoneRecord`, `check_done`, atomic job writes, plan files |
//! | `run.rs` | `run_batch`, `BatchSettings`, `BatchEvent`, `BatchProgress`, `JobOutcome`, `BatchRunReport` |
//! | `table.rs` | `status`, `StatusRow`, `JobState`, `status_csv`, `status_markdown`, `build_pack`, `merge` |

mod manifest;
mod plan;
mod run;
mod store;
mod table;

pub use manifest::{
    parse_manifest, read_manifest, BatchManifest, ChannelPick, JobOptions, OneOrMany, TermsChoice, MAX_CHANNELS,
    MAX_LIST, MAX_MATERIALS,
};
pub use plan::{
    assign, file_sha256, job_key, plan, Job, Plan, Shard, KEY_HEX, KEY_VERSION, MAX_JOBS, MAX_SHARDS, SHARD_COUNT_VAR,
};
pub use run::{run_batch, BatchEvent, BatchProgress, BatchRunReport, BatchSettings, JobOutcome, NoBatchProgress};
pub use store::{
    check_done, job_dir, DoneRecord, FailedRecord, PlanFile, DONE_FILE, DONE_FORMAT, DONE_VERSION, FAILED_FILE,
    MODEL_FILE, PLAN_FORMAT, PLAN_VERSION, REPORT_FILE,
};
pub use table::{
    build_pack, merge, status, status_csv, status_markdown, BatchStatus, JobState, MergeReport, PackEntry, StatusRow,
};
