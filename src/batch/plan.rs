//! A manifest expanded into jobs (material x channel x parametrization x
//! tolerance), each with its content-addressed key and a cost estimate; the
//! deterministic assignment of jobs to shards; the shard a process runs,
//! from `--shard i/n` or the scheduler's variables.
//!
//! # Keys
//! A job's key is the first 32 hex digits (128 bits) of the SHA-256 of a
//! text that holds everything the result depends on: the key format
//! version, the ratbrdf version, the SHA-256 of the data file's bytes, the
//! input parametrization given for it, the channel index, and the job's
//! [`FitSettings`] as JSON with `threads` set to 0 (fits give the same answer
//! on any number of threads). The file's name and the material's name are not
//! in it: renaming a file or a material does not redo its fits, and two
//! materials with the same bytes and settings share one output.
//!
//! # Shards
//! [`assign`] gives each distinct key a shard: keys in order of decreasing
//! cost (the data file's sample count, the part of a fit's time that the
//! plan can know), ties by plan order, each to the shard with the least cost
//! so far, ties to the lowest index (longest processing time first). Every
//! process computes the same assignment from the same manifest, so shards
//! need not talk to each other, and a key belongs to exactly one shard:
//! shards never write the same file.

use super::manifest::{read_manifest, ChannelPick, JobOptions};
use crate::data::{input_param_by_name, read_data_with};
use crate::error::{Error, Result};
use crate::fit::FitSettings;
use ratbrdf_eval::Parametrization;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Version of the key text (see the module docs): a change to it, or to
/// anything that changes fits without changing the settings, must bump it.
pub const KEY_VERSION: u32 = 1;

/// Hex digits of a key: 128 bits, far from any collision in a database.
pub const KEY_HEX: usize = 32;

/// Largest number of jobs a manifest may expand into: MERL's 100 materials
/// x 3 channels x 64 tolerances is 19,200; the plan files stay under
/// about 50 MB.
pub const MAX_JOBS: usize = 200_000;

/// One fit: a channel of a material's data, with one parametrization and
/// tolerance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Position in the plan (manifest order: material, channel, param, dt).
    pub index: usize,
    /// Material name.
    pub material: String,
    /// Data file as the manifest names it.
    pub data_label: String,
    /// Data file path (the manifest's folder joined with the name).
    pub data: PathBuf,
    /// Input parametrization given for an ALTA file without `#PARAM_IN`.
    pub input_param: Option<Parametrization>,
    /// Channel index in the data file.
    pub channel: usize,
    /// Channel name (`r`, `g`, `b` for three channels, else the index).
    pub channel_name: String,
    /// Short description of the settings: parametrization and tolerance.
    pub label: String,
    /// The fit settings (`threads` 0).
    pub settings: FitSettings,
    /// Content-addressed key ([`KEY_HEX`] hex digits); empty for a job whose
    /// data could not be read.
    pub key: String,
    /// Cost estimate: samples in the data file.
    pub cost: u64,
    /// SHA-256 of the data file when planned (empty if unreadable); the run
    /// checks the file still has it.
    pub data_sha256: String,
    /// Why the job cannot run (data unreadable, channel missing, invalid
    /// settings), found while planning; such a job has no shard.
    pub failure: Option<String>,
}

/// The jobs of a manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The manifest file.
    pub manifest: PathBuf,
    /// The jobs in plan order.
    pub jobs: Vec<Job>,
    /// Hash of the jobs (keys, names, labels, failures), [`KEY_HEX`] hex
    /// digits: names the plan files of one manifest.
    pub hash: String,
}

/// Hex SHA-256 of a file's bytes, streamed (no allocation of the file).
pub fn file_sha256(path: &Path) -> Result<String> {
    // A FIFO or a device (`/dev/zero`) would block or never end.
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::Data { path: path.into(), msg: "not a regular file".into() });
    }
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

/// Hex SHA-256 of bytes.
pub fn sha256(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The key of a job (see the module docs).
pub fn job_key(data_sha: &str, input_param: Option<Parametrization>, channel: usize, settings: &FitSettings) -> String {
    let mut s = settings.clone();
    s.threads = 0;
    let json = serde_json::to_string(&s).expect("settings serialise");
    let text = format!(
        "ratbrdf batch job key v{KEY_VERSION}\nratbrdf {}\ndata sha256 {data_sha}\ninput-param {}\nchannel {channel}\nsettings {json}\n",
        env!("CARGO_PKG_VERSION"),
        input_param.map_or("file", |p| p.cli_name()),
    );
    sha256(text.as_bytes())[..KEY_HEX].to_string()
}

/// `name` with a short form of the settings: `back dt 0.5`,
/// `light-view dt 10%` (relative).
fn label(param: Parametrization, dt: f64, relative: bool) -> String {
    if relative {
        // 0.07 * 100 is 7.000000000000001: the percentage to 12 significant
        // digits, without trailing zeros.
        let pc = dt * 100.0;
        let decimals = 12usize.saturating_sub(pc.abs().log10().ceil().max(0.0) as usize);
        let text = format!("{pc:.decimals$}");
        let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.').to_string() } else { text };
        format!("{} dt {text}%", param.cli_name())
    } else {
        format!("{} dt {dt}", param.cli_name())
    }
}

/// Expands a manifest into its plan. Reads every data file once (its hash,
/// sample and channel counts); a file that cannot be read, a channel it
/// lacks, or settings it cannot take make failed jobs, not an error, so that
/// one bad file does not stop a database. Errors: the manifest itself.
pub fn plan(manifest_path: &Path) -> Result<Plan> {
    let m = read_manifest(manifest_path)?;
    let base = crate::io::manifest_dir(manifest_path);
    let mut jobs: Vec<Job> = vec![];
    let too_many = || Error::Data {
        path: manifest_path.into(),
        msg: format!("the manifest expands into more than {MAX_JOBS} jobs"),
    };
    for mat in &m.materials {
        let o = mat.over(&m.defaults);
        // Channels are bounded by the list or by the data file: bound the
        // product before building it.
        let lists = o.param.as_ref().map_or(1, |p| p.to_vec().len()) * o.dt.as_ref().map_or(1, |d| d.to_vec().len());
        if jobs.len() + lists * o.channels.as_ref().map_or(1, Vec::len) > MAX_JOBS {
            return Err(too_many());
        }
        expand(&o, &base, &mut jobs).map_err(|()| too_many())?;
    }
    let mut h = Sha256::new();
    for j in &jobs {
        h.update(format!("{}\t{}\t{}\t{}\t{:?}\n", j.key, j.material, j.channel_name, j.label, j.failure).as_bytes());
    }
    let hash = hex(&h.finalize())[..KEY_HEX].to_string();
    Ok(Plan { manifest: manifest_path.into(), jobs, hash })
}

/// What varies between the jobs of one material.
struct JobSpec {
    input_param: Option<Parametrization>,
    data_sha256: String,
    channel: usize,
    channel_name: String,
    param: Parametrization,
    dt: f64,
    key: String,
    cost: u64,
    failure: Option<String>,
}

/// The jobs of one material (validated options), appended to `jobs`;
/// `Err` when they would pass [`MAX_JOBS`] (checked before they are built).
fn expand(o: &JobOptions, base: &Path, jobs: &mut Vec<Job>) -> std::result::Result<(), ()> {
    let name = o.name.clone().unwrap_or_default();
    let data_rel = o.data.clone().unwrap_or_default();
    let data = base.join(&data_rel);
    let dts = o.dt.as_ref().map_or(vec![FitSettings::default().tolerance.dt], |d| d.to_vec());
    let relative = o.relative.unwrap_or(false);
    let push = |jobs: &mut Vec<Job>, j: JobSpec| {
        jobs.push(Job {
            index: jobs.len(),
            material: name.clone(),
            data_label: data_rel.display().to_string(),
            data: data.clone(),
            input_param: j.input_param,
            channel: j.channel,
            channel_name: j.channel_name,
            label: label(j.param, j.dt, relative),
            settings: o.settings(j.param, j.dt),
            key: j.key,
            cost: j.cost,
            data_sha256: j.data_sha256,
            failure: j.failure,
        })
    };
    // A failure of the whole material: one job per tolerance, channel "?".
    let fail_all = |jobs: &mut Vec<Job>, msg: String| {
        for &dt in &dts {
            push(
                jobs,
                JobSpec {
                    input_param: None,
                    data_sha256: String::new(),
                    channel: 0,
                    channel_name: "?".into(),
                    param: Parametrization::Back,
                    dt,
                    key: String::new(),
                    cost: 0,
                    failure: Some(msg.clone()),
                },
            );
        }
    };
    if jobs.len() + dts.len() > MAX_JOBS {
        return Err(());
    }
    let input_param = match o.input_param.as_deref().map(input_param_by_name).transpose() {
        Ok(p) => p,
        Err(e) => {
            fail_all(jobs, e.to_string());
            return Ok(());
        }
    };
    let read = file_sha256(&data).and_then(|sha| read_data_with(&data, input_param).map(|d| (sha, d)));
    let (sha, d) = match read {
        Ok(x) => x,
        Err(e) => {
            fail_all(jobs, e.to_string());
            return Ok(());
        }
    };
    let params = o.param.as_ref().map_or_else(
        || vec![if d.param.is_raw() { d.param } else { Parametrization::Back }],
        |p| p.to_vec().into_iter().map(|p| if p.is_raw() { d.param } else { p }).collect(),
    );
    let names: Vec<String> = (0..d.nout).map(|c| d.channel_name(c)).collect();
    let picks: Vec<std::result::Result<usize, String>> = match &o.channels {
        None => (0..d.nout).map(Ok).collect(),
        Some(sel) => sel
            .iter()
            .map(|p| match p {
                ChannelPick::Index(i) if *i < d.nout => Ok(*i),
                ChannelPick::Name(n) => names.iter().position(|x| x == n).ok_or_else(|| n.clone()),
                ChannelPick::Index(i) => Err(i.to_string()),
            })
            .collect(),
    };
    // Bounded before anything is built: a file may have many channels.
    if jobs.len() + picks.len() * params.len() * dts.len() > MAX_JOBS {
        return Err(());
    }
    for pick in 0..picks.len() {
        for &param in &params {
            for &dt in &dts {
                let spec = match &picks[pick] {
                    Err(n) => JobSpec {
                        input_param,
                        data_sha256: String::new(),
                        channel: 0,
                        channel_name: n.clone(),
                        param,
                        dt,
                        key: String::new(),
                        cost: 0,
                        failure: Some(format!(
                            "{}: no channel '{n}' (the file's channels: {})",
                            data.display(),
                            names.join(", ")
                        )),
                    },
                    // The same channel picked twice (by name and by index):
                    // the second pick is not a job of its own.
                    Ok(c) if picks[..pick].contains(&Ok(*c)) => JobSpec {
                        input_param,
                        data_sha256: String::new(),
                        channel: *c,
                        channel_name: names[*c].clone(),
                        param,
                        dt,
                        key: String::new(),
                        cost: 0,
                        failure: Some(format!("channel '{}' is listed twice", names[*c])),
                    },
                    Ok(c) => {
                        let s = o.settings(param, dt);
                        JobSpec {
                            input_param,
                            data_sha256: sha.clone(),
                            channel: *c,
                            channel_name: names[*c].clone(),
                            param,
                            dt,
                            key: job_key(&sha, input_param, *c, &s),
                            cost: d.len() as u64,
                            failure: s.validate().err().map(|e| e.to_string()),
                        }
                    }
                };
                push(jobs, spec);
            }
        }
    }
    Ok(())
}

/// The shard of each job (`None` for failed jobs) when the plan is split
/// into `count` shards; see the module docs.
pub fn assign(plan: &Plan, count: usize) -> Vec<Option<usize>> {
    let count = count.max(1);
    // First job of each distinct key, in plan order.
    let mut owners: Vec<&Job> = vec![];
    let mut seen = std::collections::HashSet::new();
    for j in plan.jobs.iter().filter(|j| j.failure.is_none()) {
        if seen.insert(j.key.as_str()) {
            owners.push(j);
        }
    }
    owners.sort_by(|a, b| b.cost.cmp(&a.cost).then(a.index.cmp(&b.index)));
    // The least loaded shard, ties to the lowest index: a min-heap of
    // (load, index), with only the shards that can receive a key.
    let mut heap: std::collections::BinaryHeap<std::cmp::Reverse<(u64, usize)>> =
        (0..count.min(owners.len().max(1))).map(|s| std::cmp::Reverse((0, s))).collect();
    let mut shard_of = std::collections::HashMap::new();
    for j in owners {
        let std::cmp::Reverse((load, s)) = heap.pop().expect("at least one shard");
        shard_of.insert(j.key.as_str(), s);
        heap.push(std::cmp::Reverse((load + j.cost.max(1), s)));
    }
    plan.jobs.iter().map(|j| if j.failure.is_some() { None } else { shard_of.get(j.key.as_str()).copied() }).collect()
}

/// The shard a process runs: `index` of `count` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based shard index, `< count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Default for Shard {
    /// The whole plan: shard 0 of 1.
    fn default() -> Self {
        Shard { index: 0, count: 1 }
    }
}

/// Largest shard count: far above any array a scheduler runs for one
/// database, and a bound on the assignment's table.
pub const MAX_SHARDS: usize = 100_000;

/// Kubernetes has no variable for an Indexed Job's completion count: the Job
/// manifest sets this one to `spec.completions` (docs/cluster.md).
pub const SHARD_COUNT_VAR: &str = "RATBRDF_SHARD_COUNT";

impl Shard {
    /// Parses `i/n` (`0 <= i < n`), or `auto`: the scheduler's array
    /// variables from `env`, which is `std::env::var` in the command line.
    ///
    /// * Slurm job arrays: `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT` and
    ///   `SLURM_ARRAY_TASK_MIN` (index = id - min; the array must be a
    ///   contiguous range such as `--array=0-2` or `1-3`, no step).
    /// * Kubernetes Indexed Jobs: `JOB_COMPLETION_INDEX`, with the count in
    ///   [`SHARD_COUNT_VAR`].
    ///
    /// ```
    /// use ratbrdf::batch::Shard;
    /// let none = |_: &str| None;
    /// assert_eq!(Shard::parse("1/3", &none).unwrap(), Shard { index: 1, count: 3 });
    /// let slurm = |k: &str| match k {
    ///     "SLURM_ARRAY_TASK_ID" => Some("3".to_string()),
    ///     "SLURM_ARRAY_TASK_MIN" => Some("1".to_string()),
    ///     "SLURM_ARRAY_TASK_MAX" => Some("3".to_string()),
    ///     "SLURM_ARRAY_TASK_COUNT" => Some("3".to_string()),
    ///     _ => None,
    /// };
    /// assert_eq!(Shard::parse("auto", &slurm).unwrap(), Shard { index: 2, count: 3 });
    /// assert!(Shard::parse("3/3", &none).is_err());
    /// ```
    pub fn parse(s: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<Shard> {
        let bad = |m: String| Error::Settings(format!("--shard {s}: {m}"));
        let num =
            |v: &str, what: &str| v.trim().parse::<usize>().map_err(|_| bad(format!("{what} '{v}' is not a count")));
        let shard = if s.trim().eq_ignore_ascii_case("auto") {
            let var = |k: &str| env(k).filter(|v| !v.trim().is_empty());
            let slurm = var("SLURM_ARRAY_TASK_ID");
            let k8s = var("JOB_COMPLETION_INDEX");
            match (slurm, k8s) {
                (Some(_), Some(_)) => {
                    return Err(bad("both SLURM_ARRAY_TASK_ID and JOB_COMPLETION_INDEX are set".into()))
                }
                (Some(id), None) => {
                    let id = num(&id, "SLURM_ARRAY_TASK_ID")?;
                    let min = var("SLURM_ARRAY_TASK_MIN").map_or(Ok(0), |v| num(&v, "SLURM_ARRAY_TASK_MIN"))?;
                    let count = var("SLURM_ARRAY_TASK_COUNT")
                        .ok_or_else(|| bad("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not".into()))
                        .and_then(|v| num(&v, "SLURM_ARRAY_TASK_COUNT"))?;
                    if let Some(max) = var("SLURM_ARRAY_TASK_MAX") {
                        let max = num(&max, "SLURM_ARRAY_TASK_MAX")?;
                        if max < min || (max - min).checked_add(1) != Some(count) {
                            return Err(bad(format!(
                                "the Slurm array {min}-{max} has {count} tasks: give a contiguous range such as --array=0-{}",
                                count.saturating_sub(1)
                            )));
                        }
                    }
                    if id < min {
                        return Err(bad(format!("SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}")));
                    }
                    Shard { index: id - min, count }
                }
                (None, Some(i)) => {
                    let index = num(&i, "JOB_COMPLETION_INDEX")?;
                    let count = var(SHARD_COUNT_VAR)
                        .ok_or_else(|| {
                            bad(format!(
                                "JOB_COMPLETION_INDEX is set but {SHARD_COUNT_VAR} is not: set it to the Job's completions"
                            ))
                        })
                        .and_then(|v| num(&v, SHARD_COUNT_VAR))?;
                    Shard { index, count }
                }
                (None, None) => {
                    return Err(bad(
                        "neither a Slurm array (SLURM_ARRAY_TASK_ID) nor a Kubernetes Indexed Job (JOB_COMPLETION_INDEX) variable is set"
                            .into(),
                    ))
                }
            }
        } else {
            let (i, n) = s.split_once('/').ok_or_else(|| bad("expected i/n (e.g. 0/3) or auto".into()))?;
            Shard { index: num(i, "index")?, count: num(n, "count")? }
        };
        if shard.count == 0 || shard.count > MAX_SHARDS {
            return Err(bad(format!("the shard count must be 1 to {MAX_SHARDS}, got {}", shard.count)));
        }
        if shard.index >= shard.count {
            return Err(bad(format!("index {} is not below the count {}", shard.index, shard.count)));
        }
        Ok(shard)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(index: usize, key: &str, cost: u64) -> Job {
        Job {
            index,
            material: format!("m{index}"),
            data_label: String::new(),
            data: PathBuf::new(),
            input_param: None,
            channel: 0,
            channel_name: "0".into(),
            label: String::new(),
            settings: FitSettings::default(),
            key: key.into(),
            cost,
            data_sha256: String::new(),
            failure: None,
        }
    }

    #[test]
    fn assignment_balances_cost_and_keeps_a_key_on_one_shard() {
        let mut jobs = vec![job(0, "a", 100), job(1, "b", 60), job(2, "c", 50), job(3, "a", 100), job(4, "d", 10)];
        jobs.push(Job { failure: Some("bad".into()), ..job(5, "", 0) });
        let plan = Plan { manifest: PathBuf::new(), jobs, hash: String::new() };
        let s = assign(&plan, 2);
        // a (100) -> 0; b (60) -> 1; c (50) -> 1 (load 60 < 100); d (10) -> 0 (100 < 110).
        assert_eq!(s, vec![Some(0), Some(1), Some(1), Some(0), Some(0), None]);
        assert_eq!(assign(&plan, 1), vec![Some(0), Some(0), Some(0), Some(0), Some(0), None]);
        // More shards than keys: some shards get nothing, none gets a key twice.
        let s5 = assign(&plan, 5);
        assert_eq!(s5[0], s5[3]);
        assert_eq!(s5.iter().flatten().collect::<std::collections::HashSet<_>>().len(), 4);
    }

    #[test]
    fn shard_specs_and_scheduler_variables() {
        let none = |_: &str| None;
        for bad in ["", "1", "a/b", "2/2", "0/0", "auto", "-1/2"] {
            assert!(Shard::parse(bad, &none).is_err(), "{bad}");
        }
        let k8s = |k: &str| match k {
            "JOB_COMPLETION_INDEX" => Some("0".to_string()),
            SHARD_COUNT_VAR => Some("3".to_string()),
            _ => None,
        };
        assert_eq!(Shard::parse("auto", &k8s).unwrap(), Shard { index: 0, count: 3 });
        let k8s_no_count = |k: &str| (k == "JOB_COMPLETION_INDEX").then(|| "1".to_string());
        let e = Shard::parse("auto", &k8s_no_count).unwrap_err().to_string();
        assert!(e.contains(SHARD_COUNT_VAR), "{e}");
        let both = |k: &str| matches!(k, "JOB_COMPLETION_INDEX" | "SLURM_ARRAY_TASK_ID").then(|| "0".to_string());
        assert!(Shard::parse("auto", &both).is_err());
        let stepped = |k: &str| match k {
            "SLURM_ARRAY_TASK_ID" => Some("2".to_string()),
            "SLURM_ARRAY_TASK_MIN" => Some("0".to_string()),
            "SLURM_ARRAY_TASK_MAX" => Some("4".to_string()),
            "SLURM_ARRAY_TASK_COUNT" => Some("3".to_string()),
            _ => None,
        };
        let e = Shard::parse("auto", &stepped).unwrap_err().to_string();
        assert!(e.contains("contiguous"), "{e}");
    }

    #[test]
    fn keys_change_with_what_changes_the_fit_only() {
        let s = FitSettings::default();
        let k = job_key("00", None, 0, &s);
        assert_eq!(k.len(), KEY_HEX);
        assert_eq!(k, job_key("00", None, 0, &FitSettings { threads: 7, ..s.clone() }));
        assert_ne!(k, job_key("01", None, 0, &s));
        assert_ne!(k, job_key("00", None, 1, &s));
        assert_ne!(k, job_key("00", Some(Parametrization::LightView), 0, &s));
        let mut t = s.clone();
        t.tolerance.dt = 1.0;
        assert_ne!(k, job_key("00", None, 0, &t));
    }
}
