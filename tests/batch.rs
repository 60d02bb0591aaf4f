//! `ratbrdf batch`: a 6-job manifest (the three channels of a synthetic
//! MERL-layout file and three tolerances of a committed ALTA file) run in
//! one process and as three shards in three concurrent processes (one given
//! `--shard 0/3`, one the Slurm array variables, one the Kubernetes Indexed
//! Job variables) gives the same table and byte-identical models; a rerun
//! does no work; a job killed mid-fit, or whose model was damaged, is redone.
//!
//! The MERL file is written by the test (a MERL file is always 34.9 MB: 90 x
//! 90 x 180 cells x 3 channels), from an analytic BRDF on a coarse set of
//! measured cells; the ALTA file is `tests/fixtures/batch/lobe.dat`.

use ratbrdf::data::merl::{encode_merl, flat, grid_point, CELLS, DIMS, SCALE};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/batch").join(name)
}

/// Smooth r, g, b (1/sr) of the Rusinkiewicz coordinates.
fn analytic(x: [f64; 3]) -> [f64; 3] {
    let [h, d, _] = x;
    [0.1 + 0.3 * h.cos(), 0.05 + 0.2 * h.cos().powi(2), 0.2 + 0.1 * d.cos()]
}

/// Writes a MERL file measured on every 6th theta_h and theta_d cell and
/// every 12th phi_d cell (3,375 cells; the rest "not measured").
fn write_merl(path: &Path) {
    let mut raw = vec![-1.0; 3 * CELLS];
    for ih in (0..DIMS[0]).step_by(6) {
        for id in (0..DIMS[1]).step_by(6) {
            for ip in (0..DIMS[2]).step_by(12) {
                let f = analytic(grid_point(ih, id, ip));
                for c in 0..3 {
                    raw[flat(ih, id, ip) + c * CELLS] = f[c] / SCALE[c];
                }
            }
        }
    }
    std::fs::write(path, encode_merl(&raw)).unwrap();
}

const MANIFEST: &str = r#"
# Six jobs: the MERL file's three channels, the ALTA file at three tolerances.
[defaults]
max-coeffs = 40

[[material]]
name = "merl-synthetic"
data = "synthetic.binary"
param = "rusinkiewicz"
prefactor = "none"
relative = true
dt = 0.05

[[material]]
name = "lobe"
data = "lobe.dat"
dt = [0.15, 0.25, 0.4]
"#;

/// A folder with the manifest and its two data files.
fn setup(dir: &Path) -> PathBuf {
    write_merl(&dir.join("synthetic.binary"));
    std::fs::copy(fixture("lobe.dat"), dir.join("lobe.dat")).unwrap();
    let m = dir.join("materials.toml");
    std::fs::write(&m, MANIFEST).unwrap();
    m
}

fn ok(o: Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "exit {:?}\nstdout:\n{}\nstderr:\n{err}", o.status, String::from_utf8_lossy(&o.stdout));
    err
}

fn batch(manifest: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = exe();
    c.arg("batch").arg(manifest).arg("-o").arg(out).args(["--threads", "1"]).args(extra);
    for v in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "SLURM_ARRAY_TASK_MAX"] {
        c.env_remove(v);
    }
    c.env_remove("JOB_COMPLETION_INDEX").env_remove(ratbrdf::batch::SHARD_COUNT_VAR);
    c
}

fn merge(out: &Path, extra: &[&str]) -> String {
    ok(exe().arg("batch").arg("merge").arg(out).args(extra).output().unwrap());
    std::fs::read_to_string(out.join("table.csv")).unwrap()
}

/// key -> model bytes of every job folder with a model.
fn models(out: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut m = std::collections::BTreeMap::new();
    for e in std::fs::read_dir(out.join("jobs")).unwrap() {
        let p = e.unwrap().path();
        if let Ok(b) = std::fs::read(p.join("model.rbrdf")) {
            m.insert(p.file_name().unwrap().to_string_lossy().to_string(), b);
        }
    }
    m
}

/// The "N run, M skipped" counts of a run's summary line.
fn counts(stderr: &str) -> (usize, usize) {
    let line = stderr.lines().find(|l| l.contains(" run, ")).unwrap_or_else(|| panic!("no summary in\n{stderr}"));
    let n = |w: &str| -> usize {
        let i = line.find(w).unwrap();
        line[..i].trim_end().rsplit(' ').next().unwrap().parse().unwrap()
    };
    (n(" run,"), n(" skipped"))
}

#[test]
fn one_run_and_three_shards_agree_and_reruns_do_no_work() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = setup(dir.path());
    let (one, sharded) = (dir.path().join("one"), dir.path().join("sharded"));

    let err = ok(batch(&manifest, &one, &[]).output().unwrap());
    assert_eq!(counts(&err), (6, 0), "{err}");
    // One line per finished job when stderr is not a terminal.
    assert_eq!(err.lines().filter(|l| l.contains("] job ")).count(), 6, "{err}");

    // Three shards at once, in three processes: an explicit index, the Slurm
    // array variables (--array=1-3, task 2 is index 1) and the Kubernetes ones.
    let s0 = batch(&manifest, &sharded, &["--shard", "0/3"]).stderr(Stdio::piped()).spawn().unwrap();
    let s1 = batch(&manifest, &sharded, &["--shard", "auto"])
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_MAX", "3")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let s2 = batch(&manifest, &sharded, &["--shard", "auto"])
        .env("JOB_COMPLETION_INDEX", "2")
        .env(ratbrdf::batch::SHARD_COUNT_VAR, "3")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut ran = 0;
    for (i, c) in [s0, s1, s2].into_iter().enumerate() {
        let err = ok(c.wait_with_output().unwrap());
        assert!(err.contains(&format!("[shard {i}/3]")), "{err}");
        let (r, s) = counts(&err);
        // Balanced by sample count: each shard has one MERL channel and one ALTA tolerance.
        assert_eq!((r, s), (2, 0), "shard {i}: {err}");
        ran += r;
    }
    assert_eq!(ran, 6);
    let plans: Vec<_> = std::fs::read_dir(sharded.join("plans")).unwrap().collect();
    assert_eq!(plans.len(), 3, "one plan file per shard");

    let (t1, t3) = (merge(&one, &["--no-times"]), merge(&sharded, &["--no-times"]));
    assert_eq!(t1, t3, "merged tables differ");
    assert_eq!(std::fs::read(one.join("table.md")).unwrap(), std::fs::read(sharded.join("table.md")).unwrap());
    let rows: Vec<&str> = t1.lines().skip(1).collect();
    assert_eq!(rows.len(), 6, "{t1}");
    for r in &rows {
        assert!(r.contains(",fitted,"), "{t1}");
    }
    for ch in ["merl-synthetic,r,", "merl-synthetic,g,", "merl-synthetic,b,", "lobe,0,back dt 0.15,"] {
        assert!(t1.contains(ch), "{ch} missing:\n{t1}");
    }
    let (m1, m3) = (models(&one), models(&sharded));
    assert_eq!(m1.len(), 6);
    assert_eq!(m1, m3, "models differ between the single run and the shards");

    // The documented Slurm script (docs/cluster/batch.sbatch), run as the
    // three tasks of `sbatch --array=0-2` would run it.
    let slurm = dir.path().join("slurm");
    for task in 0..3 {
        let mut c = Command::new("bash");
        c.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cluster/batch.sbatch"))
            .arg(&manifest)
            .arg(&slurm)
            .env("RATBRDF", env!("CARGO_BIN_EXE_ratbrdf"))
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "0")
            .env("SLURM_ARRAY_TASK_MAX", "2")
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .env("SLURM_CPUS_PER_TASK", "1")
            .env_remove("JOB_COMPLETION_INDEX");
        let err = ok(c.output().unwrap());
        assert_eq!(counts(&err), (2, 0), "task {task}: {err}");
    }
    assert_eq!(merge(&slurm, &["--no-times"]), t1);
    assert_eq!(models(&slurm), m1);

    // With times, only the seconds column differs.
    let timed = merge(&one, &[]);
    assert!(timed.lines().next().unwrap().contains(",seconds,"));
    let drop_seconds = |t: &str| -> String {
        t.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(10);
                f.join(",")
            })
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    };
    assert_eq!(drop_seconds(&timed), t1);

    // A rerun does no work and changes no output.
    let done = one.join("jobs").join(m1.keys().next().unwrap()).join("done.json");
    let before = std::fs::read(&done).unwrap();
    let err = ok(batch(&manifest, &one, &[]).output().unwrap());
    assert_eq!(counts(&err), (0, 6), "{err}");
    assert_eq!(std::fs::read(&done).unwrap(), before);

    // A damaged model is not done: that job alone runs again, to the same bytes.
    let key = m1.keys().nth(2).unwrap().clone();
    let model = one.join("jobs").join(&key).join("model.rbrdf");
    let mut bytes = m1[&key].clone();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x20;
    std::fs::write(&model, &bytes).unwrap();
    let status =
        String::from_utf8(exe().args(["batch", "status"]).arg(&one).arg("--csv").output().unwrap().stdout).unwrap();
    assert!(status.contains(&format!("{},pending,", &key[..12])), "{status}");
    let err = ok(batch(&manifest, &one, &[]).output().unwrap());
    assert_eq!(counts(&err), (1, 5), "{err}");
    assert_eq!(std::fs::read(&model).unwrap(), m1[&key]);

    // The pack of the fitted models: the MERL channels joined into one material.
    let pack = dir.path().join("db.rbpack");
    ok(exe().args(["batch", "merge"]).arg(&one).arg("--pack").arg(&pack).output().unwrap());
    let p = ratbrdf::output::scene::load_pack(&pack).unwrap();
    let names: Vec<&str> = p.names().collect();
    assert_eq!(names, ["merl-synthetic", "lobe@back dt 0.15", "lobe@back dt 0.25", "lobe@back dt 0.4"]);
    assert_eq!(p.get("merl-synthetic").unwrap().channels.len(), 3);
}

#[test]
fn a_job_killed_mid_fit_is_redone() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("lobe.dat"), dir.path().join("lobe.dat")).unwrap();
    let yellow = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat");
    // A fast job, then a slow one (about 5 s on one thread: every size to 45
    // certified infeasible).
    let manifest = dir.path().join("m.toml");
    std::fs::write(
        &manifest,
        format!(
            "[[material]]\nname = \"fast\"\ndata = \"lobe.dat\"\ndt = 0.4\n\n[[material]]\nname = \"slow\"\ndata = {:?}\n\
             retro-half = true\ndt = 1.0\nmax-coeffs = 45\n",
            yellow.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let plan = ratbrdf::batch::plan(&manifest).unwrap();
    let slow_key = plan.jobs[1].key.clone();
    let slow_dir = out.join("jobs").join(&slow_key);
    let mut child = batch(&manifest, &out, &[]).stderr(Stdio::null()).spawn().unwrap();
    // The slow job's folder appears when it starts; kill the process 1 s into it.
    let start = Instant::now();
    while !slow_dir.exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "the slow job never started");
        if let Some(s) = child.try_wait().unwrap() {
            panic!("the batch ended ({s}) before the slow job started");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_secs(1));
    assert!(child.try_wait().unwrap().is_none(), "the slow job ended within 1 s: the test needs a slower one");
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    assert!(ratbrdf::batch::check_done(&out, &slow_key).is_none());
    assert!(!slow_dir.join("done.json").exists() && !slow_dir.join("report.json").exists());
    let s = ratbrdf::batch::status(&out).unwrap();
    assert_eq!(s.rows[0].state, ratbrdf::batch::JobState::Fitted);
    assert_eq!(s.rows[1].state, ratbrdf::batch::JobState::Pending);

    let err = ok(batch(&manifest, &out, &[]).output().unwrap());
    assert_eq!(counts(&err), (1, 1), "{err}");
    let s = ratbrdf::batch::status(&out).unwrap();
    assert_eq!(s.rows[1].state, ratbrdf::batch::JobState::NoFit, "{err}");
    // No temporary file is left beside the outputs.
    for e in std::fs::read_dir(&slow_dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(["done.json", "report.json"].contains(&n.as_str()), "left over: {n}");
    }

    // Killed while being redone (--force): its earlier done.json must not
    // make it count as done.
    let mut child = batch(&manifest, &out, &["--force"]).stderr(Stdio::null()).spawn().unwrap();
    let start = Instant::now();
    while slow_dir.join("done.json").exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "the slow job was never restarted");
        assert!(child.try_wait().unwrap().is_none(), "the batch ended before the slow job restarted");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_secs(1));
    assert!(child.try_wait().unwrap().is_none(), "the slow job ended within 1 s");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(ratbrdf::batch::check_done(&out, &slow_key).is_none());
    assert_eq!(ratbrdf::batch::status(&out).unwrap().rows[1].state, ratbrdf::batch::JobState::Pending);
    let err = ok(batch(&manifest, &out, &[]).output().unwrap());
    assert_eq!(counts(&err), (1, 1), "{err}");
}

#[test]
fn failures_are_rows_with_the_message_and_the_exit_status() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("lobe.dat"), dir.path().join("lobe.dat")).unwrap();
    std::fs::write(dir.path().join("bad.dat"), "#DIM 3 1\n0.1 0.2 0.3 x\n").unwrap();
    let manifest = dir.path().join("m.toml");
    std::fs::write(
        &manifest,
        "[[material]]\nname = \"ok\"\ndata = \"lobe.dat\"\ndt = 0.4\nchannels = [0, 3]\n\n\
         [[material]]\nname = \"bad\"\ndata = \"bad.dat\"\n\n[[material]]\nname = \"gone\"\ndata = \"missing.dat\"\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = batch(&manifest, &out, &[]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    // Planning failures count against shard 0 only: one bad file fails one task.
    let o = batch(&manifest, &dir.path().join("out-s1"), &["--shard", "1/2"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let t = merge(&out, &["--no-times"]);
    let rows: Vec<&str> = t.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{t}");
    assert!(rows[0].starts_with("ok,0,back dt 0.4,") && rows[0].contains(",fitted,"), "{t}");
    assert!(rows[1].contains(",failed,") && rows[1].contains("no channel '3'"), "{t}");
    assert!(rows[2].starts_with("bad,") && rows[2].contains("bad.dat:2:"), "{t}");
    assert!(rows[3].starts_with("gone,") && rows[3].contains("missing.dat"), "{t}");

    // A manifest error names the file and the line, and runs nothing.
    std::fs::write(&manifest, "[[material]]\nname = \"ok\"\ndata = \"lobe.dat\"\ndtt = 0.4\n").unwrap();
    let o = batch(&manifest, &dir.path().join("out2"), &[]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("m.toml:4:") && err.contains("dtt"), "{err}");
    assert!(!dir.path().join("out2").join("jobs").exists());
}

/// The documented Kubernetes Job runs every index with `--shard auto` and a
/// shard count equal to its completions.
#[test]
fn the_documented_indexed_job_sets_the_shard_count_to_its_completions() {
    let y = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cluster/batch-indexed-job.yaml"))
        .unwrap();
    let value = |key: &str| -> String {
        let l = y.lines().find(|l| l.trim_start().starts_with(key)).unwrap_or_else(|| panic!("no {key}"));
        l.split_once(':').unwrap().1.trim().trim_matches('"').to_string()
    };
    assert_eq!(value("completionMode:"), "Indexed");
    let completions = value("completions:");
    let i = y.find(&format!("name: {}", ratbrdf::batch::SHARD_COUNT_VAR)).expect("the shard count variable");
    let after = &y[i..];
    let v = after.lines().nth(1).unwrap().trim();
    assert_eq!(v, format!("value: \"{completions}\""));
    assert!(y.contains(r#""batch","#) && y.contains(r#""--shard", "auto""#));
}

/// The example manifest of docs/cluster.md plans six jobs over the
/// repository's files, none failed.
#[test]
fn the_documented_example_manifest_plans_six_jobs() {
    let p = ratbrdf::batch::plan(&Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cluster/example.toml")).unwrap();
    assert_eq!(p.jobs.len(), 6);
    assert!(p.jobs.iter().all(|j| j.failure.is_none()), "{:?}", p.jobs.iter().map(|j| &j.failure).collect::<Vec<_>>());
    let shards = ratbrdf::batch::assign(&p, 3);
    for s in 0..3 {
        assert_eq!(shards.iter().filter(|x| **x == Some(s)).count(), 2, "{shards:?}");
    }
}

/// A data file replaced after planning is not fitted under the old file's
/// key; a channel listed twice is one job; relative tolerances print as
/// written.
#[test]
fn a_changed_file_fails_its_job_and_duplicates_are_refused() {
    use ratbrdf::batch::{plan, run_batch, BatchSettings, JobOutcome, NoBatchProgress};
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("lobe.dat"), dir.path().join("lobe.dat")).unwrap();
    let manifest = dir.path().join("m.toml");
    std::fs::write(
        &manifest,
        "[[material]]\nname = \"l\"\ndata = \"lobe.dat\"\nchannels = [0, \"0\"]\nrelative = true\ndt = 0.07\n",
    )
    .unwrap();
    let p = plan(&manifest).unwrap();
    assert_eq!(p.jobs.len(), 2);
    assert_eq!(p.jobs[0].label, "back dt 7%");
    assert!(p.jobs[0].failure.is_none());
    assert!(p.jobs[1].failure.as_deref().unwrap().contains("listed twice"), "{:?}", p.jobs[1].failure);
    // The file changes between the plan and the run.
    let text = std::fs::read_to_string(dir.path().join("lobe.dat")).unwrap();
    let cut: Vec<&str> = text.lines().take(200).collect();
    std::fs::write(dir.path().join("lobe.dat"), cut.join("\n") + "\n").unwrap();
    let out = dir.path().join("out");
    let r = run_batch(&p, &out, &BatchSettings::default(), &NoBatchProgress, &ratbrdf::NoProgress).unwrap();
    match &r.jobs[..] {
        [(0, JobOutcome::Failed(m))] => assert!(m.contains("changed since the batch was planned"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert!(ratbrdf::batch::check_done(&out, &p.jobs[0].key).is_none());
    // Planned again, the job has the new file's key and runs.
    let p2 = plan(&manifest).unwrap();
    assert_ne!(p2.jobs[0].key, p.jobs[0].key);
    let r = run_batch(&p2, &out, &BatchSettings::default(), &NoBatchProgress, &ratbrdf::NoProgress).unwrap();
    assert_eq!(r.ran(), 1);
}

/// Shards that planned different jobs (here: the manifest edited between
/// two shards) are reported, by the run and by `status`.
#[test]
fn shards_with_different_plans_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("lobe.dat"), dir.path().join("lobe.dat")).unwrap();
    let manifest = dir.path().join("m.toml");
    std::fs::write(&manifest, "[[material]]\nname = \"l\"\ndata = \"lobe.dat\"\ndt = [0.4, 0.5]\n").unwrap();
    let out = dir.path().join("out");
    let err = ok(batch(&manifest, &out, &["--shard", "0/2"]).output().unwrap());
    assert!(!err.contains("warning"), "{err}");
    std::fs::write(&manifest, "[[material]]\nname = \"l\"\ndata = \"lobe.dat\"\ndt = [0.4, 0.6]\n").unwrap();
    let err = ok(batch(&manifest, &out, &["--shard", "1/2"]).output().unwrap());
    assert!(err.contains("warning: plans/ holds 1 plan file(s) of another plan for 2 shards"), "{err}");
    let o = exe().args(["batch", "status"]).arg(&out).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("planned other jobs"), "{e}");
    // `ratbrdf batch` alone prints its help, naming the subcommands.
    let o = exe().arg("batch").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(help.contains("status") && help.contains("merge"), "{help}");
    // `status` of a folder that is not a batch output says so.
    let o = exe().args(["batch", "status"]).arg(dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not the output folder of `ratbrdf batch`"));
}
