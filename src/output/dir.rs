//! An output folder written as a whole ([`OutputDir`]) and single files written atomically
//! ([`write_atomic`]): a failure part-way (a full disk, an error, a kill) leaves no partial
//! file, and the previous outputs as they were.
//!
//! The tool touches only what it wrote: a folder keeps a manifest ([`MANIFEST`]) of the files a
//! run put there, a folder the tool did not make is used only when it is empty or holds such a
//! manifest, and a commit replaces or removes only files the manifest lists. Every file is
//! created exclusively (`O_CREAT | O_EXCL`: never through a symlink planted at its name), under
//! a name no other process can guess in advance, and moved into place by `rename`, which
//! replaces a name and never writes through it.

use super::OutputError;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The prefix of the staging folders and temporary files this crate writes.
pub const STAGING_PREFIX: &str = ".hzd-ndob-writing-";

/// The manifest an output folder keeps: the files the last committed run wrote there, one
/// name per line after its header.
pub const MANIFEST: &str = ".hzd-ndob-manifest";

/// The manifest's first line.
const MANIFEST_HEADER: &str = "# hzd-ndob outputs: the files below were written by hzd-ndob and are replaced by its next run into this folder";

/// A process-wide counter, so that two writers in one process never share a name.
static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh staging name: the pid (for orphan clean-up), a counter and 64 bits no other process can
/// predict (the clock and the address space mixed), so that nobody can plant a file or a
/// symlink at it beforehand (and [`create_new`] refuses one that is there anyway).
pub fn fresh_name() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    h.write_usize(&COUNTER as *const AtomicUsize as usize);
    format!(
        "{STAGING_PREFIX}{}-{}-{}-{:016x}",
        std::process::id(),
        host_tag(),
        COUNTER.fetch_add(1, Ordering::Relaxed),
        h.finish()
    )
}

/// This machine's tag in staging names: 8 hex digits of a hash of its host name (`x` when the
/// name is unknown), so that a folder shared between machines (one `--out` for the shards of a
/// cluster job) never has a live run's staging folder judged orphaned by another machine.
fn host_tag() -> String {
    use std::hash::{Hash, Hasher};
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    if name.is_empty() {
        return "x".into();
    }
    // A fixed hasher (not RandomState): every process on the machine computes the same tag.
    let mut h = std::collections::hash_map::DefaultHasher::new();
    name.hash(&mut h);
    format!("{:08x}", h.finish() as u32)
}

/// Create the file `path` for writing, exclusively: an error if anything — a file, a folder, a
/// symlink, dangling or not — is already there, so nothing is ever written through a link.
pub fn create_new(path: &Path) -> std::io::Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
}

/// The names a folder's manifest lists (`None`: no manifest). A manifest that is a symlink or
/// not a regular file counts as none.
fn read_manifest(dir: &Path) -> Result<Option<Vec<String>>, OutputError> {
    let p = dir.join(MANIFEST);
    match std::fs::symlink_metadata(&p) {
        Ok(m) if m.is_file() => {}
        Ok(_) => return Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(OutputError::file(&p, e)),
    }
    let text = std::fs::read_to_string(&p).map_err(|e| OutputError::file(&p, e))?;
    let mut lines = text.lines();
    if lines.next() != Some(MANIFEST_HEADER) {
        return Ok(None);
    }
    Ok(Some(
        lines
            .filter(|l| !l.is_empty() && !l.contains('/') && *l != "." && *l != "..")
            .map(String::from)
            .collect(),
    ))
}

/// Whether `name` is a sweep's journal (`runs.partial.csv`, `runs.shard-i-of-n.partial.csv`),
/// which a sweep keeps beside its outputs until it finishes.
fn is_journal(name: &str) -> bool {
    name == "runs.partial.csv"
        || name
            .strip_prefix("runs.shard-")
            .and_then(|r| r.strip_suffix(".partial.csv"))
            .and_then(|r| r.split_once("-of-"))
            .is_some_and(|(i, n)| {
                !i.is_empty()
                    && !n.is_empty()
                    && (i.bytes().chain(n.bytes())).all(|b| b.is_ascii_digit())
            })
}

/// The entries of `dir` that are not this tool's bookkeeping (staging folders, the manifest,
/// a sweep's journal).
fn user_entries(dir: &Path) -> Result<Vec<String>, OutputError> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| OutputError::file(dir, e))? {
        let e = e.map_err(|e| OutputError::file(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with(STAGING_PREFIX) && name != MANIFEST && !is_journal(&name) {
            v.push(name);
        }
    }
    v.sort();
    Ok(v)
}

/// Whether a staging name was made on this machine by a process that no longer runs (Linux:
/// `/proc/<pid>`; elsewhere, or made on another machine, or by an unknown host, nothing is
/// judged dead).
fn is_orphan(name: &str) -> bool {
    let mut parts = name.strip_prefix(STAGING_PREFIX).unwrap_or("").split('-');
    let (Some(pid), Some(host)) = (
        parts.next().and_then(|p| p.parse::<u32>().ok()),
        parts.next(),
    ) else {
        return false;
    };
    let here = host_tag();
    here != "x"
        && host == here
        && Path::new("/proc/self").exists()
        && !Path::new(&format!("/proc/{pid}")).exists()
}

/// An output folder whose files are written into a private staging folder inside it and moved
/// into place together by [`OutputDir::commit`]. Until then the folder holds the previous
/// outputs untouched; dropped without a commit (an error on the way), the staging folder is
/// removed. Made before the work starts, it checks that the folder can be written.
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    staging: PathBuf,
    /// The files the previous run listed in the manifest (the only ones a commit may replace
    /// or remove).
    previous: Vec<String>,
    /// Whether `create` made the folder (then dropping without a commit removes it again, if
    /// empty: a failed run leaves nothing).
    created: bool,
    committed: bool,
}

impl OutputDir {
    /// The folder `dir` (created if missing), checked writable by creating the staging folder.
    /// A folder that exists is used only if it is empty or holds the manifest of an earlier
    /// run ([`MANIFEST`]): else it is refused, naming what is in it, and nothing is touched.
    /// Staging folders left by killed runs of this tool are removed.
    pub fn create(dir: &Path) -> Result<Self, OutputError> {
        if std::fs::symlink_metadata(dir).is_ok() && !dir.exists() {
            return Err(OutputError::file(
                dir,
                "is a symlink to nothing: give a folder (or a symlink to one)",
            ));
        }
        if dir.exists() && !dir.is_dir() {
            return Err(OutputError::file(dir, "is a file, not a folder"));
        }
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| OutputError::file(dir, e))?;
        let previous = match read_manifest(dir)? {
            Some(names) => names,
            None => {
                let theirs = user_entries(dir)?;
                if let Some(first) = theirs.first() {
                    return Err(OutputError::file(
                        dir,
                        format!(
                            "holds {} file(s) hzd-ndob did not write (e.g. '{first}') and no {MANIFEST} of an earlier run: give an empty or new folder (nothing of yours is replaced)",
                            theirs.len()
                        ),
                    ));
                }
                Vec::new()
            }
        };
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(STAGING_PREFIX) && is_orphan(&name) {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        let staging = dir.join(fresh_name());
        std::fs::create_dir(&staging).map_err(|e| {
            OutputError::file(dir, format!("cannot write outputs into this folder: {e}"))
        })?;
        Ok(OutputDir {
            dir: dir.to_path_buf(),
            staging,
            previous,
            created,
            committed: false,
        })
    }

    /// The folder the outputs end up in.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The staging folder: write the outputs here (give it to functions that write several
    /// files).
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// Where to write the output `name` (in the staging folder).
    pub fn file(&self, name: &str) -> PathBuf {
        self.staging.join(name)
    }

    /// An error about a staged file, told of the file's place in the folder (where the user
    /// will look for it).
    pub fn located(&self, e: OutputError) -> OutputError {
        let relocate = |p: PathBuf| match p.strip_prefix(&self.staging) {
            Ok(rest) => self.dir.join(rest),
            Err(_) => p,
        };
        match e {
            OutputError::File { path, reason } => OutputError::File {
                path: relocate(path),
                reason,
            },
            OutputError::Draw { path, reason } => OutputError::Draw {
                path: relocate(path),
                reason,
            },
        }
    }

    /// Move every staged file into the folder, replacing the previous run's, remove the files
    /// the previous run's manifest lists that this run did not write, and write the new
    /// manifest. A staged name that a file not in the manifest already has (a file of the
    /// user's) stops the commit before anything moves. Returns the names written, sorted.
    pub fn commit(self) -> Result<Vec<String>, OutputError> {
        self.commit_as(true)
    }

    /// [`OutputDir::commit`] keeping the previous run's files (they stay in the manifest):
    /// for outputs that add to a folder, as the shards of one sweep do.
    pub fn commit_adding(self) -> Result<Vec<String>, OutputError> {
        self.commit_as(false)
    }

    fn commit_as(mut self, replace: bool) -> Result<Vec<String>, OutputError> {
        self.committed = true;
        let mut names: Vec<String> = std::fs::read_dir(&self.staging)
            .map_err(|e| OutputError::file(&self.staging, e))?
            .map(|e| {
                e.map(|e| e.file_name().to_string_lossy().into_owned())
                    .map_err(|e| OutputError::file(&self.staging, e))
            })
            .collect::<Result<_, _>>()?;
        names.sort();
        for n in &names {
            let to = self.dir.join(n);
            if std::fs::symlink_metadata(&to).is_ok() && !self.previous.contains(n) {
                return Err(OutputError::file(
                    &to,
                    format!("exists and was not written by hzd-ndob (not in {MANIFEST}): not replaced; move it away or give another folder"),
                ));
            }
        }
        // The manifest lists the union until the stale files are gone, so a kill in between
        // leaves every file the tool wrote listed.
        let mut listed: Vec<String> = names.clone();
        listed.extend(self.previous.iter().filter(|p| !names.contains(p)).cloned());
        self.write_manifest(&listed)?;
        for n in &names {
            let (from, to) = (self.staging.join(n), self.dir.join(n));
            std::fs::rename(&from, &to).map_err(|e| OutputError::file(&to, e))?;
        }
        if !replace {
            return Ok(names);
        }
        for n in &self.previous {
            let p = self.dir.join(n);
            let is_file = std::fs::symlink_metadata(&p).is_ok_and(|m| !m.is_dir());
            if !names.contains(n) && is_file {
                std::fs::remove_file(&p).map_err(|e| {
                    OutputError::file(&p, format!("removing the previous run's file: {e}"))
                })?;
            }
        }
        self.write_manifest(&names)?;
        Ok(names)
        // (Drop removes the now empty staging folder.)
    }

    /// Replace the manifest by one listing `names` (written in the staging folder, renamed into
    /// place).
    fn write_manifest(&self, names: &[String]) -> Result<(), OutputError> {
        use std::io::Write;
        let tmp = self.staging.join(MANIFEST);
        let _ = std::fs::remove_file(&tmp);
        let mut f = create_new(&tmp).map_err(|e| OutputError::file(&tmp, e))?;
        let mut text = format!("{MANIFEST_HEADER}\n");
        for n in names {
            text.push_str(n);
            text.push('\n');
        }
        f.write_all(text.as_bytes())
            .map_err(|e| OutputError::file(&tmp, e))?;
        let to = self.dir.join(MANIFEST);
        std::fs::rename(&tmp, &to).map_err(|e| OutputError::file(&to, e))
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.staging);
        if self.created && !self.committed {
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

/// Check, before the work that produces it, that the file `path` can be written: its folder
/// is made if missing and a temporary file is created in it and removed; a folder at `path`
/// itself is refused.
pub fn check_writable(path: &Path) -> Result<(), OutputError> {
    if path.is_dir() {
        return Err(OutputError::file(path, "is a folder, not a file"));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| OutputError::file(dir, e))?;
    }
    TempFile::create(path)
        .map(drop)
        .map_err(|e| OutputError::file(path, format!("cannot be written: {e}")))
}

/// A temporary file beside `path` that replaces it on [`TempFile::persist`] and is removed
/// if dropped before (an error on the way): [`write_atomic`] for writers that cannot be put in
/// a closure.
#[derive(Debug)]
pub(crate) struct TempFile {
    tmp: PathBuf,
    path: PathBuf,
}

impl TempFile {
    /// The temporary file for `path`, created and opened for writing.
    pub fn create(path: &Path) -> std::io::Result<(Self, std::io::BufWriter<std::fs::File>)> {
        let name = path
            .file_name()
            .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
        let tmp = path.with_file_name(format!("{}-{name}", fresh_name()));
        let f = create_new(&tmp)?;
        let t = TempFile {
            tmp,
            path: path.to_path_buf(),
        };
        Ok((t, std::io::BufWriter::new(f)))
    }

    /// Flush `w` (the writer [`TempFile::create`] gave) and move the file into place.
    pub fn persist(self, w: std::io::BufWriter<std::fs::File>) -> std::io::Result<()> {
        w.into_inner().map_err(|e| e.into_error())?;
        std::fs::rename(&self.tmp, &self.path)
        // (Drop finds nothing left to remove.)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Write the file `path` atomically: `write` fills a temporary file beside it, which replaces
/// `path` only if everything was written and flushed; on an error the temporary file is
/// removed and `path` is as it was. (Against errors and kills, not power loss: no fsync.)
pub fn write_atomic<E: From<std::io::Error>>(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), E>,
) -> Result<(), E> {
    let (t, mut w) = TempFile::create(path)?;
    write(&mut w)?;
    Ok(t.persist(w)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn temp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hzd-ndob-dir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_failed_write_leaves_the_previous_file_and_no_temporary() {
        let d = temp("atomic");
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("runs.csv");
        std::fs::write(&p, "old\n").unwrap();
        let r: Result<(), std::io::Error> = write_atomic(&p, |w| {
            w.write_all(b"new, half")?;
            Err(std::io::Error::other("disk full"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old\n");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        write_atomic::<std::io::Error>(&p, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_folder_is_replaced_as_a_whole_and_only_the_tools_files_are_touched() {
        let d = temp("folder");
        std::fs::create_dir_all(&d).unwrap();
        // An orphaned staging folder of a killed run here (pid beyond any real one) is cleaned
        // up; one of another machine (a cluster's shared folder) is not.
        let orphan = d.join(format!("{STAGING_PREFIX}4294967-{}-0-0", host_tag()));
        std::fs::create_dir(&orphan).unwrap();
        let elsewhere = d.join(format!("{STAGING_PREFIX}4294967-notthis-0-0"));
        std::fs::create_dir(&elsewhere).unwrap();
        // A run that fails part-way changes nothing (and its staging folder goes).
        {
            let o = OutputDir::create(&d).unwrap();
            assert!(!orphan.exists());
            assert!(elsewhere.exists());
            std::fs::remove_dir(&elsewhere).unwrap();
            std::fs::write(o.file("timeseries.csv"), "half").unwrap();
        }
        assert!(names(&d).is_empty());
        // Two runs: the second replaces the first's files and removes the one it did not write.
        let o = OutputDir::create(&d).unwrap();
        for f in ["timeseries.csv", "fig.png"] {
            std::fs::write(o.file(f), "old").unwrap();
        }
        assert_eq!(o.commit().unwrap(), ["fig.png", "timeseries.csv"]);
        assert_eq!(names(&d), [MANIFEST, "fig.png", "timeseries.csv"]);
        // A file of the user's beside them is never touched.
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let o = OutputDir::create(&d).unwrap();
        let e = o.located(OutputError::file(&o.file("fig.png"), "disk full"));
        assert_eq!(
            e.to_string(),
            format!("{}: disk full", d.join("fig.png").display())
        );
        std::fs::write(o.file("timeseries.csv"), "new").unwrap();
        assert_eq!(o.commit().unwrap(), ["timeseries.csv"]);
        assert_eq!(names(&d), [MANIFEST, "notes.txt", "timeseries.csv"]);
        assert_eq!(
            std::fs::read_to_string(d.join("timeseries.csv")).unwrap(),
            "new"
        );
        assert_eq!(
            std::fs::read_to_string(d.join("notes.txt")).unwrap(),
            "mine"
        );
        // A user's file at the name of an output this run writes stops the commit whole.
        std::fs::write(d.join("fig.png"), "mine too").unwrap();
        let o = OutputDir::create(&d).unwrap();
        std::fs::write(o.file("timeseries.csv"), "newer").unwrap();
        std::fs::write(o.file("fig.png"), "newer").unwrap();
        let e = o.commit().unwrap_err().to_string();
        assert!(
            e.contains("fig.png") && e.contains("not written by hzd-ndob"),
            "{e}"
        );
        assert_eq!(
            std::fs::read_to_string(d.join("fig.png")).unwrap(),
            "mine too"
        );
        assert_eq!(
            std::fs::read_to_string(d.join("timeseries.csv")).unwrap(),
            "new"
        );
        // Adding (a sweep's shards into one folder) keeps what is there.
        std::fs::remove_file(d.join("fig.png")).unwrap();
        let o = OutputDir::create(&d).unwrap();
        std::fs::write(o.file("runs.shard-1-of-2.csv"), "1").unwrap();
        o.commit_adding().unwrap();
        assert_eq!(
            names(&d),
            [
                MANIFEST,
                "notes.txt",
                "runs.shard-1-of-2.csv",
                "timeseries.csv"
            ]
        );
        // A file is checked writable before the work.
        check_writable(&d.join("sub/gait.toml")).unwrap();
        assert!(d.join("sub").is_dir() && std::fs::read_dir(d.join("sub")).unwrap().count() == 0);
        assert!(check_writable(&d).is_err());
        // A folder that cannot be made is an error naming it.
        let file = d.join("notes.txt").join("sub");
        let e = OutputDir::create(&file).unwrap_err().to_string();
        assert!(e.contains("notes.txt"), "{e}");
        // A folder it made is gone again when nothing was committed.
        drop(OutputDir::create(&d.join("new")).unwrap());
        assert!(!d.join("new").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// A folder of the user's (files, no manifest) is refused before anything is written, and
    /// a dangling symlink as the folder says what it is.
    #[test]
    fn a_folder_the_tool_did_not_write_is_refused() {
        let d = temp("theirs");
        std::fs::create_dir_all(&d).unwrap();
        for f in ["torques.png", "animation.gif"] {
            std::fs::write(d.join(f), "mine").unwrap();
        }
        let e = OutputDir::create(&d).unwrap_err().to_string();
        assert!(
            e.contains("did not write") && e.contains("animation.gif"),
            "{e}"
        );
        assert_eq!(names(&d), ["animation.gif", "torques.png"]);
        // A sweep's journal alone is the tool's.
        let j = temp("journal");
        std::fs::create_dir_all(&j).unwrap();
        std::fs::write(j.join("runs.shard-2-of-8.partial.csv"), "x").unwrap();
        OutputDir::create(&j).unwrap().commit().unwrap();
        std::fs::write(j.join("runs.shard-x-of-8.partial.csv"), "x").unwrap();
        std::fs::remove_file(j.join(MANIFEST)).unwrap();
        assert!(OutputDir::create(&j).is_err());
        #[cfg(unix)]
        {
            let link = d.join("out");
            std::os::unix::fs::symlink(d.join("nowhere"), &link).unwrap();
            let e = OutputDir::create(&link).unwrap_err().to_string();
            assert!(e.contains("symlink to nothing"), "{e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_dir_all(&j).unwrap();
    }

    /// Files are created exclusively: a symlink planted at a temporary's name (or any other
    /// name) is never written through.
    #[cfg(unix)]
    #[test]
    fn nothing_is_written_through_a_planted_symlink() {
        let d = temp("symlink");
        std::fs::create_dir_all(&d).unwrap();
        let victim = d.join("victim.txt");
        std::fs::write(&victim, "precious").unwrap();
        let planted = d.join("planted");
        std::os::unix::fs::symlink(&victim, &planted).unwrap();
        assert!(create_new(&planted).is_err());
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        // A fresh name cannot be guessed from the pid and a counter alone.
        let (a, b) = (fresh_name(), fresh_name());
        assert_ne!(a, b);
        assert!(a.starts_with(&format!("{STAGING_PREFIX}{}-", std::process::id())));
        assert_eq!(a.rsplit('-').next().unwrap().len(), 16, "{a}");
        // A symlink at the target's own name is replaced, its target untouched.
        let target = d.join("gait.toml");
        std::os::unix::fs::symlink(&victim, &target).unwrap();
        write_atomic::<std::io::Error>(&target, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        assert!(!std::fs::symlink_metadata(&target).unwrap().is_symlink());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
