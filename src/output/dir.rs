//! An output folder written as a whole ([`OutputDir`]) and single files written atomically
//! ([`write_atomic`]): a failure part-way (a full disk, an error, a kill) leaves no partial
//! file, and the previous outputs as they were.
//!
//! The tool touches only what it wrote: a folder keeps a manifest ([`MANIFEST`]) of the files a
//! run put there, a folder the tool did not make is used only when it is empty or holds such a
//! manifest, and a commit replaces or removes only files the manifest lists, as one step that is
//! undone whole if it cannot finish ([`super::commit`]). One writer at a time
//! ([`super::lock`]). Every file is created exclusively (`O_CREAT | O_EXCL`: never through a
//! symlink planted at its name), under a name no other process can guess in advance, and moved
//! into place by `rename`, which replaces a name and never writes through it.

use super::commit::{self, ASIDE, RECORD};
use super::fresh::host_tag;
pub use super::fresh::{create_new, fresh_name, STAGING_PREFIX};
use super::lock::{FolderLock, Role, LOCK};
use super::manifest::{self, Manifest, MANIFEST};
use super::OutputError;
use std::path::{Path, PathBuf};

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
/// the lock, a sweep's journal).
fn user_entries(dir: &Path) -> Result<Vec<String>, OutputError> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| OutputError::file(dir, e))? {
        let e = e.map_err(|e| OutputError::file(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with(STAGING_PREFIX)
            && name != MANIFEST
            && name != LOCK
            && !is_journal(&name)
        {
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
/// removed. Made before the work starts, it checks that the folder can be written, and holds
/// the folder's lock until dropped.
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    staging: PathBuf,
    role: Role,
    lock: FolderLock,
    /// Whether `create` made the folder (then dropping without a commit removes it again, if
    /// empty: a failed run leaves nothing).
    created: bool,
    committed: bool,
}

impl OutputDir {
    /// The folder `dir` (created if missing) for a run that replaces its outputs, checked
    /// writable by creating the staging folder. A folder that exists is used only if it is
    /// empty or holds the manifest of an earlier run ([`MANIFEST`]): else it is refused, naming
    /// what is in it, and nothing is touched. A folder another run is writing into is refused.
    /// What killed runs of this tool left (staging folders, a commit cut short) is cleaned up.
    pub fn create(dir: &Path) -> Result<Self, OutputError> {
        Self::open(dir, Role::Replacing)
    }

    /// [`OutputDir::create`] for outputs that add to the folder's (a sweep's shard `slot`, or
    /// with `None` the merge of shards): [`OutputDir::commit`] then keeps the previous files,
    /// and several such writers can share the folder (never two with the same slot).
    pub fn create_adding(dir: &Path, slot: Option<u64>) -> Result<Self, OutputError> {
        Self::open(dir, Role::Adding { slot })
    }

    fn open(dir: &Path, role: Role) -> Result<Self, OutputError> {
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
        // Read-only checks first: a folder of the user's is left exactly as it was.
        Self::check_ours(dir)?;
        let lock = FolderLock::take(dir, role)?;
        {
            let _commits = lock.commit()?;
            Self::clean_up(dir)?;
        }
        Self::check_ours(dir)?;
        let staging = dir.join(fresh_name());
        std::fs::create_dir(&staging).map_err(|e| {
            OutputError::file(dir, format!("cannot write outputs into this folder: {e}"))
        })?;
        Ok(OutputDir {
            dir: dir.to_path_buf(),
            staging,
            role,
            lock,
            created,
            committed: false,
        })
    }

    /// Refuse a folder with files of the user's and no manifest.
    fn check_ours(dir: &Path) -> Result<Manifest, OutputError> {
        if let Some(m) = manifest::read_manifest(dir)? {
            return Ok(m);
        }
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
        Ok(Manifest::default())
    }

    /// Remove the staging folders of writers that died, first undoing a commit one of them cut
    /// short. The caller holds the commit lock, so (where the locks work) a commit record is
    /// always a dead writer's; a staging folder without one is judged by its pid, and only on
    /// the machine that made it (a cluster's live shard elsewhere is never touched).
    fn clean_up(dir: &Path) -> Result<(), OutputError> {
        // A writer killed just after its exchange left the previous outputs beside the folder.
        #[cfg(target_os = "linux")]
        if let Some(x) = manifest::read_manifest(dir)?.and_then(|m| m.retired) {
            super::exchange::recover(dir, dir, &x);
        }
        let Ok(entries) = std::fs::read_dir(dir) else {
            return Ok(());
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let path = e.path();
            if !name.starts_with(STAGING_PREFIX) || !path.is_dir() {
                continue;
            }
            let record = path.join(RECORD).exists();
            if (record && FolderLock::WORKS) || is_orphan(&name) {
                commit::recover(dir, &path)?;
                let _ = std::fs::remove_dir_all(&path);
            }
        }
        Ok(())
    }

    /// Die here, as a killed process would: the lock goes, the staging folder (and a commit
    /// record in it) stays.
    #[cfg(test)]
    fn die(mut self) {
        self.staging = PathBuf::new();
        self.committed = true;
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

    /// Move every staged file into the folder and write the new manifest, in one step that is
    /// undone whole on an error (and by the next writer after a kill). A run that replaces the
    /// outputs ([`OutputDir::create`]) also removes the files the previous manifest lists that
    /// it did not write; one that adds ([`OutputDir::create_adding`]) keeps them. A staged name
    /// that a file not in the manifest already has (a file of the user's) stops the commit
    /// before anything moves. Returns the names written, sorted. Once only.
    pub fn commit(&mut self) -> Result<Vec<String>, OutputError> {
        if self.committed {
            return Err(OutputError::file(&self.dir, "already committed"));
        }
        self.committed = true;
        let _commits = self.lock.commit()?;
        // Read under the commit lock: another shard's commit since `create` is kept.
        let before = manifest::read_manifest(&self.dir)?;
        let before_names = before.as_ref().map_or_else(Vec::new, |m| m.names.clone());
        let mut names: Vec<String> = std::fs::read_dir(&self.staging)
            .map_err(|e| OutputError::file(&self.staging, e))?
            .map(|e| {
                e.map(|e| e.file_name().to_string_lossy().into_owned())
                    .map_err(|e| OutputError::file(&self.staging, e))
            })
            .filter(|n| {
                n.as_ref()
                    .map_or(true, |n| n != ASIDE && n != RECORD && n != MANIFEST)
            })
            .collect::<Result<_, _>>()?;
        names.sort();
        let is_folder =
            |n: &str| std::fs::symlink_metadata(self.dir.join(n)).is_ok_and(|m| m.is_dir());
        for n in &names {
            let to = self.dir.join(n);
            let there = std::fs::symlink_metadata(&to).is_ok();
            if there && (!before_names.contains(n) || is_folder(n)) {
                return Err(OutputError::file(
                    &to,
                    format!("exists and was not written by hzd-ndob (not in {MANIFEST}, or a folder): not replaced; move it away or give another folder"),
                ));
            }
        }
        let (retire, listed): (Vec<String>, Vec<String>) = match self.role {
            // (A folder at a listed name is not the tool's: outputs are files. It stays.)
            Role::Replacing => (
                before_names
                    .iter()
                    .filter(|p| !names.contains(p) && !is_folder(p))
                    .cloned()
                    .collect(),
                names.clone(),
            ),
            Role::Adding { .. } => {
                let mut l = names.clone();
                l.extend(before_names.iter().filter(|p| !names.contains(p)).cloned());
                (Vec::new(), l)
            }
        };
        let replacing = self.role == Role::Replacing;
        commit::run(
            &self.dir,
            &self.staging,
            before,
            (names.clone(), retire),
            &listed,
            replacing,
        )?;
        let _ = std::fs::remove_dir_all(&self.staging);
        Ok(names)
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.staging);
        // Where the tool has no outputs, its lock goes too (removed while held; a writer that
        // opened it meanwhile sees it gone and opens the new one: `FolderLock::take`).
        if self.role == Role::Replacing && !self.dir.join(MANIFEST).exists() {
            let _ = std::fs::remove_file(self.dir.join(LOCK));
        }
        // A folder this run made goes again if empty.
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
        let mut o = OutputDir::create(&d).unwrap();
        for f in ["timeseries.csv", "fig.png"] {
            std::fs::write(o.file(f), "old").unwrap();
        }
        assert_eq!(o.commit().unwrap(), ["fig.png", "timeseries.csv"]);
        assert_eq!(names(&d), [LOCK, MANIFEST, "fig.png", "timeseries.csv"]);
        // A file of the user's beside them is never touched.
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        drop(o);
        let mut o = OutputDir::create(&d).unwrap();
        let e = o.located(OutputError::file(&o.file("fig.png"), "disk full"));
        assert_eq!(
            e.to_string(),
            format!("{}: disk full", d.join("fig.png").display())
        );
        std::fs::write(o.file("timeseries.csv"), "new").unwrap();
        assert_eq!(o.commit().unwrap(), ["timeseries.csv"]);
        assert_eq!(names(&d), [LOCK, MANIFEST, "notes.txt", "timeseries.csv"]);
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
        drop(o);
        let mut o = OutputDir::create(&d).unwrap();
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
        drop(o);
        let mut o = OutputDir::create_adding(&d, Some(1)).unwrap();
        std::fs::write(o.file("runs.shard-1-of-2.csv"), "1").unwrap();
        o.commit().unwrap();
        assert_eq!(
            names(&d),
            [
                LOCK,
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

    /// Every file of a folder but the lock, with its content (the manifest's without the
    /// names of commits, which differ from run to run).
    fn snapshot(d: &Path) -> Vec<(String, String)> {
        names(d)
            .into_iter()
            .filter(|n| n != LOCK)
            .map(|n| {
                let text = std::fs::read_to_string(d.join(&n)).unwrap_or_else(|_| "<dir>".into());
                let text: Vec<&str> = (text.lines())
                    .filter(|l| !l.starts_with("# commit ") && !l.starts_with("# retired "))
                    .collect();
                (n, text.join("\n"))
            })
            .collect()
    }

    /// A commit that fails at any of its moves leaves the previous outputs whole; one killed
    /// there is undone by the next writer, before anything else.
    #[test]
    fn a_commit_cut_short_leaves_the_previous_outputs_whole() {
        // The undo log (the exchange has its own test below).
        super::super::faults::disable_exchange(true);
        let d = temp("cut");
        let stage = |files: &[&str], tag: &str| {
            let o = OutputDir::create(&d).unwrap();
            for f in files {
                std::fs::write(o.file(f), format!("{tag} {f}")).unwrap();
            }
            o
        };
        stage(&["a.csv", "b.png", "c.json"], "old")
            .commit()
            .unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let before = snapshot(&d);
        // The next run writes a.csv, b.png, d.txt and retires c.json: 1 + 2 + 2 + 1 moves.
        let new = ["a.csv", "b.png", "d.txt"];
        for kill in [false, true] {
            for k in 0..6 {
                let mut o = stage(&new, "new");
                super::super::faults::fail_at(k, kill);
                let e = o.commit().unwrap_err().to_string();
                assert!(e.contains("injected fault"), "{e}");
                if kill {
                    assert_ne!(snapshot(&d), before, "move {k}");
                    o.die();
                    drop(OutputDir::create(&d).unwrap());
                } else {
                    assert!(e.contains("nothing changed"), "{e}");
                    drop(o);
                }
                assert_eq!(snapshot(&d), before, "kill {kill}, move {k}");
            }
        }
        // Uninjected, it goes through.
        stage(&new, "new").commit().unwrap();
        let after: Vec<String> = snapshot(&d).into_iter().map(|(n, _)| n).collect();
        assert_eq!(after, [MANIFEST, "a.csv", "b.png", "d.txt", "notes.txt"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// The folder's inode (which an exchange changes and the undo log keeps).
    #[cfg(target_os = "linux")]
    fn inode(p: &Path) -> u64 {
        use std::os::unix::fs::MetadataExt;
        std::fs::symlink_metadata(p).unwrap().ino()
    }

    /// The entries of `parent` a commit leaves beside its folder (none once it is done).
    fn siblings(parent: &Path) -> Vec<String> {
        let mut v = names(parent);
        v.retain(|n| n.starts_with(STAGING_PREFIX));
        v
    }

    /// A run that replaces the outputs commits by one exchange of folders: the folder then
    /// holds the new outputs, your files (the same files: hard links), its mode; an error
    /// before the exchange falls back to the undo log, a kill before it leaves the previous
    /// outputs exactly, a kill after it the new ones, and the next writer removes what was
    /// left beside the folder (moving back a file made in it meanwhile).
    #[cfg(target_os = "linux")]
    #[test]
    fn a_commit_by_exchange_is_one_step_and_keeps_your_files() {
        use std::os::unix::fs::PermissionsExt;
        let parent = temp("exchange");
        let d = parent.join("out");
        let stage = |files: &[&str], tag: &str| {
            let o = OutputDir::create(&d).unwrap();
            for f in files {
                std::fs::write(o.file(f), format!("{tag} {f}")).unwrap();
            }
            o
        };
        let old = ["a.csv", "b.png", "c.json"];
        let new = ["a.csv", "b.png", "d.txt"];
        stage(&old, "old").commit().unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o750)).unwrap();
        let notes = inode(&d.join("notes.txt"));
        let before = snapshot(&d);
        let ino = inode(&d);
        stage(&new, "new").commit().unwrap();
        let after = snapshot(&d);
        let listed: Vec<&str> = after.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(listed, [MANIFEST, "a.csv", "b.png", "d.txt", "notes.txt"]);
        assert_eq!(after[1].1, "new a.csv");
        assert_eq!(after[0].1.lines().count(), 4, "{}", after[0].1);
        assert_ne!(inode(&d), ino, "the folder was exchanged");
        assert_eq!(inode(&d.join("notes.txt")), notes);
        let mode = std::fs::metadata(&d).unwrap().permissions().mode() & 0o7777;
        assert_eq!(mode, 0o750);
        assert!(siblings(&parent).is_empty());
        // Steps: the sibling made, 5 links (lock, notes.txt, 3 outputs), the manifest, the
        // exchange, then past it.
        let reset = || {
            stage(&old, "old").commit().unwrap();
            assert_eq!(snapshot(&d), before);
        };
        for k in 0..9 {
            reset();
            let ino = inode(&d);
            let mut o = stage(&new, "new");
            super::super::faults::fail_at(k, false);
            o.commit().unwrap();
            assert_eq!(snapshot(&d), after, "error at step {k}");
            assert_eq!(inode(&d) != ino, k == 8, "exchanged, error at step {k}");
            assert!(siblings(&parent).is_empty(), "error at step {k}");
        }
        for k in 0..9 {
            reset();
            let mut o = stage(&new, "new");
            super::super::faults::fail_at(k, true);
            assert!(o.commit().is_err());
            o.die();
            let whole = if k < 8 { &before } else { &after };
            let mut seen = snapshot(&d);
            seen.retain(|(n, _)| !n.starts_with(STAGING_PREFIX));
            assert_eq!(&seen, whole, "kill at step {k} (before the clean-up)");
            if k == 8 {
                let [x] = &siblings(&parent)[..] else {
                    panic!("{:?}", siblings(&parent))
                };
                std::fs::write(parent.join(x).join("late.txt"), "made meanwhile").unwrap();
            }
            drop(OutputDir::create(&d).unwrap());
            assert!(siblings(&parent).is_empty(), "kill at step {k}");
            if k == 8 {
                let late = std::fs::read_to_string(d.join("late.txt")).unwrap();
                assert_eq!(late, "made meanwhile");
                std::fs::remove_file(d.join("late.txt")).unwrap();
            }
            assert_eq!(&snapshot(&d), whole, "kill at step {k}, cleaned up");
        }
        // A folder inside (yours) cannot be linked: the undo log, same result.
        std::fs::create_dir(d.join("mine")).unwrap();
        let ino = inode(&d);
        stage(&new, "newer").commit().unwrap();
        assert_eq!(inode(&d), ino);
        assert_eq!(
            std::fs::read_to_string(d.join("d.txt")).unwrap(),
            "newer d.txt"
        );
        std::fs::remove_dir(d.join("mine")).unwrap();
        // Through a symlink to the folder: the undo log (the link stays a link).
        let link = parent.join("link");
        std::os::unix::fs::symlink(&d, &link).unwrap();
        let mut o = OutputDir::create(&link).unwrap();
        std::fs::write(o.file("e.txt"), "via link").unwrap();
        o.commit().unwrap();
        assert_eq!(inode(&d), ino);
        assert!(std::fs::symlink_metadata(&link).unwrap().is_symlink());
        assert_eq!(
            std::fs::read_to_string(d.join("e.txt")).unwrap(),
            "via link"
        );
        drop(o);
        // Shards add to a folder they share: the undo log.
        let mut s = OutputDir::create_adding(&d, Some(0)).unwrap();
        std::fs::write(s.file("runs.shard-0-of-2.csv"), "0").unwrap();
        s.commit().unwrap();
        assert_eq!(inode(&d), ino);
        std::fs::remove_dir_all(&parent).unwrap();
    }

    /// One writer per folder: a second is refused with words, shards share it (never one
    /// shard twice) and their commits all stay listed.
    #[cfg(target_os = "linux")]
    #[test]
    fn one_writer_per_folder_and_shards_beside_each_other() {
        let d = temp("lock");
        let a = OutputDir::create(&d).unwrap();
        let e = OutputDir::create(&d).unwrap_err().to_string();
        assert!(
            e.contains("another hzd-ndob run is writing into this folder")
                && e.contains(&format!("pid {}", std::process::id())),
            "{e}"
        );
        assert!(OutputDir::create_adding(&d, Some(1)).is_err());
        drop(a);
        let mut s1 = OutputDir::create_adding(&d, Some(1)).unwrap();
        let mut s2 = OutputDir::create_adding(&d, Some(2)).unwrap();
        let e = OutputDir::create_adding(&d, Some(1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("as shard 1"), "{e}");
        assert!(OutputDir::create(&d).is_err());
        std::fs::write(s1.file("runs.shard-1-of-2.csv"), "1").unwrap();
        std::fs::write(s2.file("runs.shard-2-of-2.csv"), "2").unwrap();
        s2.commit().unwrap();
        s1.commit().unwrap();
        drop((s1, s2));
        let m = manifest::read_manifest(&d).unwrap().unwrap();
        assert_eq!(m.names, ["runs.shard-1-of-2.csv", "runs.shard-2-of-2.csv"]);
        // A lock file planted as a symlink is not followed.
        let e2 = temp("lock-link");
        std::fs::create_dir_all(&e2).unwrap();
        std::os::unix::fs::symlink(d.join("runs.shard-1-of-2.csv"), e2.join(LOCK)).unwrap();
        assert!(OutputDir::create(&e2).is_err());
        assert_eq!(
            std::fs::read_to_string(d.join("runs.shard-1-of-2.csv")).unwrap(),
            "1"
        );
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_dir_all(&e2).unwrap();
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
