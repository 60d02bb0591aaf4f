//! Output files are written to a temporary file in the target directory,
//! synced, and renamed into place, so a failure never leaves a half-written
//! file; [`check_outputs`] refuses, before any work, outputs that would
//! clobber an input or each other, or that could not be written.

use crate::error::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Most symlinks followed when resolving an output path (as the kernel's
/// own limit for path lookups, `MAXSYMLINKS` = 40 on Linux): a loop of
/// links is an error, not a hang.
const MAX_SYMLINK_HOPS: usize = 40;

/// Where writing `path` really goes: a symlink is written through to its
/// target (the link stays a link), also a dangling one (its target is
/// created); anything else is the path itself.
fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_SYMLINK_HOPS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&p)?;
                p = if target.is_absolute() {
                    target
                } else {
                    p.parent().map_or_else(|| target.clone(), |d| d.join(&target))
                };
            }
            _ => return Ok(p),
        }
    }
    Err(std::io::Error::other(format!("more than {MAX_SYMLINK_HOPS} symbolic links (a loop?)")))
}

/// A key that is equal for two paths naming the same file: the canonical
/// path of an existing file, else the canonical directory joined with the
/// file name (an output that does not exist yet).
fn identity(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = std::fs::canonicalize(path) {
        return Some(p);
    }
    let name = path.file_name()?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(std::fs::canonicalize(dir).ok()?.join(name))
}

/// Checks the output paths of one command before it does any work:
/// no output is one of `inputs` or another output, each output's directory
/// exists, and an existing output (after following symlinks) is a regular
/// file, never a directory, FIFO or device. A long fit into a missing
/// directory thus fails at once instead of after the fit, and `export m.json
/// -o m.json` cannot replace the model it reads.
pub fn check_outputs(inputs: &[&Path], outputs: &[&Path]) -> Result<()> {
    let settings = |msg: String| Err(Error::Settings(msg));
    let ins: Vec<(PathBuf, &Path)> = inputs.iter().filter_map(|p| identity(p).map(|i| (i, *p))).collect();
    let mut seen: Vec<(PathBuf, &Path)> = vec![];
    for &out in outputs {
        let dir = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            return settings(format!("cannot write {}: directory {} does not exist", out.display(), dir.display()));
        }
        if let Ok(m) = std::fs::metadata(out) {
            if !m.is_file() {
                return settings(format!("refusing to replace {}: it is not a regular file", out.display()));
            }
        }
        let Some(id) = identity(out) else { continue };
        if let Some((_, i)) = ins.iter().find(|(k, _)| *k == id) {
            return settings(format!(
                "output {} is the input {}: refusing to overwrite it",
                out.display(),
                i.display()
            ));
        }
        if let Some((_, o)) = seen.iter().find(|(k, _)| *k == id) {
            return settings(format!("outputs {} and {} are the same file", o.display(), out.display()));
        }
        seen.push((id, out));
    }
    Ok(())
}

/// Writes `path` atomically: `body` writes into a temporary file beside it,
/// which is synced to disk and renamed over `path` only when `body`, the
/// flush and the sync succeed. A symlink at `path` is written through to its
/// target; an existing `path` that is not a regular file (a directory, FIFO
/// or device such as `/dev/null`) is refused, never replaced. On any error
/// the temporary file is removed.
pub fn write_atomic(path: &Path, body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let shown = path;
    let target = resolve(path).map_err(|e| Error::io(path, e))?;
    let path = target.as_path();
    if let Ok(m) = std::fs::metadata(path) {
        if !m.is_file() {
            return Err(Error::Settings(format!("refusing to replace {}: it is not a regular file", shown.display())));
        }
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    sweep_stale_temp_files(dir);
    let tmp = tempfile::Builder::new()
        .prefix(&temp_prefix(std::process::id()))
        .suffix(TEMP_SUFFIX)
        .tempfile_in(dir)
        .map_err(|e| Error::io(path, e))?;
    let _pending = Pending::register(tmp.path());
    {
        let mut w = BufWriter::new(tmp.as_file());
        body(&mut w).map_err(|e| Error::io(path, e))?;
        w.flush().map_err(|e| Error::io(path, e))?;
    }
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    // Temporary files are created 0600; give the result ordinary permissions.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644)).map_err(|e| Error::io(path, e))?;
    }
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Suffix of [`write_atomic`]'s temporary files.
const TEMP_SUFFIX: &str = ".tmp";

/// Prefix of the temporary files process `pid` writes:
/// `.ratbrdf-<host>-<pid>-` then random characters. The host and pid let a
/// later run tell a file left by a killed writer (`kill -9`, power loss)
/// from one a live writer is still filling, also in a directory that several
/// machines share (cluster jobs).
fn temp_prefix(pid: u32) -> String {
    format!(".ratbrdf-{}-{pid}-", host_name())
}

/// This machine's name as it may appear in a file name (`_` for anything but
/// ASCII letters, digits and `.`; `host` when unknown).
fn host_name() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default();
    let name: String =
        raw.trim().chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' { c } else { '_' }).take(64).collect();
    if name.is_empty() {
        "host".into()
    } else {
        name
    }
}

/// Whether process `pid` is alive on this machine: `Some` only where the
/// answer is known (Linux's `/proc`), so elsewhere nothing is swept.
fn process_alive(pid: u32) -> Option<bool> {
    let proc_root = Path::new("/proc/self");
    if !proc_root.exists() {
        return None;
    }
    Some(Path::new("/proc").join(pid.to_string()).exists())
}

/// Age (seconds since the last modification) below which a temporary file
/// is never swept. A write renames its temporary within seconds; processes
/// in other PID namespaces on the same host (containers sharing a folder)
/// have process ids this process cannot see, so "the process no longer
/// runs" alone could remove the temporary of a live write.
pub const STALE_TEMP_AGE: f64 = 600.0;

/// Removes, from `dir`, temporary files that [`write_atomic`] left when its
/// process was killed before it could clean up: those named for this host
/// and a process that no longer runs, last modified more than
/// [`STALE_TEMP_AGE`] ago. Files of live processes, of other hosts, recent
/// ones, or of unknown form are left alone; errors are ignored (the sweep is
/// tidying, not part of the write).
pub fn sweep_stale_temp_files(dir: &Path) {
    let Some(true) = process_alive(std::process::id()) else { return };
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let ours = format!(".ratbrdf-{}-", host_name());
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(rest) = name.strip_prefix(&ours).filter(|_| name.ends_with(TEMP_SUFFIX)) else { continue };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age.as_secs_f64() > STALE_TEMP_AGE);
        if old && process_alive(pid) == Some(false) && e.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Temporary files being written now, so that an interrupt (Ctrl-C, SIGTERM)
/// can remove them before the process exits ([`remove_pending_temp_files`]).
static PENDING: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Registration of one temporary file in [`PENDING`] for its lifetime.
struct Pending(PathBuf);

impl Pending {
    fn register(p: &Path) -> Pending {
        if let Ok(mut v) = PENDING.lock() {
            v.push(p.to_path_buf());
        }
        Pending(p.to_path_buf())
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        if let Ok(mut v) = PENDING.lock() {
            v.retain(|q| q != &self.0);
        }
    }
}

/// Removes the temporary files of writes in progress. For a signal handler
/// that is about to end the process (the CLI's Ctrl-C and SIGTERM handler):
/// the targets stay as they were, and no `.ratbrdf-*.tmp` is left behind.
pub fn remove_pending_temp_files() {
    remove_pending(|_| true)
}

/// Removes the pending temporary files that `which` selects.
fn remove_pending(which: impl Fn(&Path) -> bool) {
    let paths = match PENDING.lock() {
        Ok(v) => v.clone(),
        Err(p) => p.into_inner().clone(),
    };
    for p in paths.iter().filter(|p| which(p)) {
        let _ = std::fs::remove_file(p);
    }
}

/// The folder a manifest's relative paths are relative to: the manifest's
/// own folder (`.` for a bare file name). Join paths to it with
/// [`Path::join`], which keeps absolute paths as they are.
pub fn manifest_dir(manifest: &Path) -> PathBuf {
    match manifest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes bytes atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

/// The last output of a command that writes several: writes `bytes` to
/// `path` atomically, and if that fails removes the outputs in `written`
/// (already written by the same command), so that a command leaves all its
/// outputs or none.
pub fn write_last_or_remove(path: &Path, bytes: &[u8], written: &[&Path]) -> Result<()> {
    write_bytes_atomic(path, bytes).inspect_err(|_| {
        for w in written {
            let _ = std::fs::remove_file(w);
        }
    })
}

/// Reads a text file: an I/O error names the file, bytes that are not UTF-8
/// name the line they are on. A UTF-8 byte-order mark is dropped, and a file
/// whose lines end in CR alone (classic Mac) gets LF line ends, so that
/// editors' conventions never turn a valid file into "no header".
pub fn read_text(path: &Path) -> Result<String> {
    let mut bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.starts_with(&[0xEF, 0xBB, 0xBF]) {
        bytes.drain(..3);
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        let upto = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
        Error::Parse { path: path.into(), line, msg: "not valid UTF-8 text".into() }
    })?;
    Ok(if text.contains('\r') && !text.contains('\n') { text.replace('\r', "\n") } else { text })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_order_marks_and_cr_line_ends_are_read() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("t.dat");
        std::fs::write(&p, b"\xEF\xBB\xBF#DIM 3 1\r1 2 3 4\r").unwrap();
        assert_eq!(read_text(&p).unwrap(), "#DIM 3 1\n1 2 3 4\n");
        std::fs::write(&p, b"#DIM 3 1\r\n1 2 3 4\r\n").unwrap();
        assert_eq!(read_text(&p).unwrap().lines().collect::<Vec<_>>(), ["#DIM 3 1", "1 2 3 4"]);
        std::fs::write(&p, b"ok\n\xFF\n").unwrap();
        assert!(read_text(&p).unwrap_err().to_string().contains(":2: not valid UTF-8"));
    }

    #[test]
    fn outputs_that_clobber_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let input = d.path().join("m.json");
        std::fs::write(&input, "{}").unwrap();
        let same = d.path().join(".").join("m.json");
        let e = check_outputs(&[&input], &[&same]).unwrap_err().to_string();
        assert!(e.contains("is the input"), "{e}");
        let a = d.path().join("a.txt");
        let e = check_outputs(&[], &[&a, &d.path().join("./a.txt")]).unwrap_err().to_string();
        assert!(e.contains("are the same file"), "{e}");
        let e = check_outputs(&[], &[&d.path().join("missing/x.json")]).unwrap_err().to_string();
        assert!(e.contains("does not exist"), "{e}");
        let e = check_outputs(&[], &[d.path()]).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        check_outputs(&[&input], &[&a]).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn symlinks_are_written_through_and_devices_refused() {
        let d = tempfile::tempdir().unwrap();
        let target = d.path().join("target.txt");
        std::fs::write(&target, "old").unwrap();
        let link = d.path().join("link.txt");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_bytes_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "the link stays a link");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        let e = write_bytes_atomic(Path::new("/dev/null"), b"x").unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let e = write_bytes_atomic(d.path(), b"x").unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let left: Vec<_> = std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 2, "no temporary left behind: {left:?}");
        // A dangling link is written through too: its target is created.
        let missing = d.path().join("sub-missing.txt");
        let dangling = d.path().join("dangling.txt");
        std::os::unix::fs::symlink("sub-missing.txt", &dangling).unwrap();
        write_bytes_atomic(&dangling, b"made").unwrap();
        assert!(std::fs::symlink_metadata(&dangling).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(&missing).unwrap(), "made");
        // A loop of links is an error.
        let (a, b) = (d.path().join("a.txt"), d.path().join("b.txt"));
        std::os::unix::fs::symlink(&b, &a).unwrap();
        std::os::unix::fs::symlink(&a, &b).unwrap();
        assert!(write_bytes_atomic(&a, b"x").unwrap_err().to_string().contains("symbolic links"));
    }

    /// Issue 13, item 8: a writer killed with `kill -9` leaves its temporary
    /// file; the next write into that directory removes it, but never the
    /// file of a live writer, of another host, or a file of another form.
    #[test]
    #[cfg(target_os = "linux")]
    fn stale_temporaries_of_dead_writers_are_swept() {
        let d = tempfile::tempdir().unwrap();
        // A pid that is certainly dead: a child that has been waited for.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = d.path().join(format!("{}abc123{TEMP_SUFFIX}", temp_prefix(dead)));
        let live = d.path().join(format!("{}def456{TEMP_SUFFIX}", temp_prefix(std::process::id())));
        let other_host = d.path().join(format!(".ratbrdf-elsewhere-{dead}-x{TEMP_SUFFIX}"));
        let user = d.path().join(format!(".ratbrdf-{}-notes.txt", host_name()));
        // A dead pid's temporary written just now: perhaps a live writer in
        // another PID namespace, so it stays.
        let recent = d.path().join(format!("{}ghi789{TEMP_SUFFIX}", temp_prefix(dead)));
        let an_hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        for p in [&stale, &live, &other_host, &user, &recent] {
            std::fs::write(p, "partial").unwrap();
            if p != &recent {
                std::fs::File::options().write(true).open(p).unwrap().set_modified(an_hour_ago).unwrap();
            }
        }
        write_bytes_atomic(&d.path().join("m.json"), b"{}").unwrap();
        assert!(!stale.exists(), "a dead writer's old temporary is removed");
        assert!(live.exists() && other_host.exists() && user.exists() && recent.exists());
        assert_eq!(std::fs::read_to_string(d.path().join("m.json")).unwrap(), "{}");
    }

    /// An interrupt's cleanup removes the temporary files of writes in
    /// progress, and only those.
    #[test]
    fn pending_temporaries_are_removed_on_request() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("big.json");
        let seen = std::sync::Mutex::new(None);
        write_atomic(&out, |w| {
            let tmp: Vec<PathBuf> = std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().path()).collect();
            assert_eq!(tmp.len(), 1, "{tmp:?}");
            assert!(PENDING.lock().unwrap().contains(&tmp[0]));
            // What the signal handler does mid-write (limited to this
            // test's folder: other tests write in parallel).
            remove_pending(|p| p.starts_with(d.path()));
            *seen.lock().unwrap() = Some(tmp[0].clone());
            w.write_all(b"x")
        })
        .unwrap_err();
        let tmp = seen.into_inner().unwrap().unwrap();
        assert!(!tmp.exists() && !out.exists(), "neither the temporary nor a target is left");
        assert!(!PENDING.lock().unwrap().contains(&tmp), "deregistered");
    }
}
