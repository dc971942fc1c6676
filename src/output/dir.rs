//! An output folder written as a whole ([`OutputDir`]) and single files written atomically
//! ([`write_atomic`]): a failure part-way (a full disk, an error, a kill) leaves no partial
//! file, and the previous outputs as they were.

use super::OutputError;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The prefix of the staging folders and temporary files this crate writes.
pub const STAGING_PREFIX: &str = ".hzd-ndob-writing-";

/// A process-wide counter, so that two writers in one process never share a name.
static COUNTER: AtomicUsize = AtomicUsize::new(0);

fn staging_name() -> String {
    format!(
        "{STAGING_PREFIX}{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// Whether a staging name was made by a process that no longer runs (Linux: `/proc/<pid>`;
/// elsewhere nothing is judged dead).
fn is_orphan(name: &str) -> bool {
    let Some(pid) = name
        .strip_prefix(STAGING_PREFIX)
        .and_then(|r| r.split('-').next())
        .and_then(|p| p.parse::<u32>().ok())
    else {
        return false;
    };
    Path::new("/proc/self").exists() && !Path::new(&format!("/proc/{pid}")).exists()
}

/// An output folder whose files are written into a private staging folder inside it and moved
/// into place together by [`OutputDir::commit`]. Until then the folder holds the previous
/// outputs untouched; dropped without a commit (an error on the way), the staging folder is
/// removed. Made before the work starts, it checks that the folder can be written.
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    staging: PathBuf,
    /// Whether `create` made the folder (then dropping without a commit removes it again, if
    /// empty: a failed run leaves nothing).
    created: bool,
    committed: bool,
}

impl OutputDir {
    /// The folder `dir` (created if missing), checked writable by creating the staging folder.
    /// Staging folders left by killed runs of this tool are removed.
    pub fn create(dir: &Path) -> Result<Self, OutputError> {
        if dir.exists() && !dir.is_dir() {
            return Err(OutputError::file(dir, "is a file, not a folder"));
        }
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| OutputError::file(dir, e))?;
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(STAGING_PREFIX) && is_orphan(&name) {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        let staging = dir.join(staging_name());
        std::fs::create_dir(&staging).map_err(|e| {
            OutputError::file(dir, format!("cannot write outputs into this folder: {e}"))
        })?;
        Ok(OutputDir {
            dir: dir.to_path_buf(),
            staging,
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

    /// Move every staged file into the folder, replacing the previous run's, then remove the
    /// files named in `owned` (every file the command can write) that this run did not write,
    /// so no output of an earlier run stays beside this one's. Other files are never touched.
    /// Returns the names written, sorted.
    pub fn commit(mut self, owned: &[String]) -> Result<Vec<String>, OutputError> {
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
            let (from, to) = (self.staging.join(n), self.dir.join(n));
            std::fs::rename(&from, &to).map_err(|e| OutputError::file(&to, e))?;
        }
        for n in owned {
            let p = self.dir.join(n);
            if !names.contains(n) && p.is_file() {
                std::fs::remove_file(&p).map_err(|e| {
                    OutputError::file(&p, format!("removing the previous run's file: {e}"))
                })?;
            }
        }
        Ok(names)
        // (Drop removes the now empty staging folder.)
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
        let tmp = path.with_file_name(format!("{}-{name}", staging_name()));
        let f = std::fs::File::create(&tmp)?;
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

    #[test]
    fn a_folder_is_replaced_as_a_whole_and_only_owned_files_are_removed() {
        let d = temp("folder");
        std::fs::create_dir_all(&d).unwrap();
        for f in ["timeseries.csv", "fig.png", "notes.txt"] {
            std::fs::write(d.join(f), "old").unwrap();
        }
        // An orphaned staging folder of a killed run (pid beyond any real one) is cleaned up.
        let orphan = d.join(format!("{STAGING_PREFIX}4294967-0"));
        std::fs::create_dir(&orphan).unwrap();
        // A run that fails part-way changes nothing.
        {
            let o = OutputDir::create(&d).unwrap();
            assert!(!orphan.exists());
            std::fs::write(o.file("timeseries.csv"), "half").unwrap();
        }
        let names = |d: &Path| {
            let mut v: Vec<String> = std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        };
        assert_eq!(names(&d), ["fig.png", "notes.txt", "timeseries.csv"]);
        let o = OutputDir::create(&d).unwrap();
        let e = o.located(OutputError::file(&o.file("fig.png"), "disk full"));
        assert_eq!(
            e.to_string(),
            format!("{}: disk full", d.join("fig.png").display())
        );
        drop(o);
        assert_eq!(
            std::fs::read_to_string(d.join("timeseries.csv")).unwrap(),
            "old"
        );
        // A run that completes replaces its files and removes its own stale ones only.
        let o = OutputDir::create(&d).unwrap();
        std::fs::write(o.file("timeseries.csv"), "new").unwrap();
        let owned = ["timeseries.csv", "fig.png"].map(String::from);
        assert_eq!(o.commit(&owned).unwrap(), ["timeseries.csv"]);
        assert_eq!(names(&d), ["notes.txt", "timeseries.csv"]);
        assert_eq!(
            std::fs::read_to_string(d.join("timeseries.csv")).unwrap(),
            "new"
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
}
