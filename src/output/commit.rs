//! The commit of an output folder as one step that is undone whole if it cannot finish: the
//! folder's manifest ([`MANIFEST`]) and the record a commit keeps while it moves files
//! ([`RECORD`]).
//!
//! A commit first writes its record in its staging folder (what it installs, what it retires,
//! the manifest before it), then moves each previous file it replaces or retires aside into
//! the staging folder, each new file into place, and last renames the new manifest, which
//! carries the record's id, into place: that rename is the commit point. An error before it
//! puts every previous file back and restores the manifest; so does the next writer into the
//! folder if the process was killed before it ([`recover`]). The technique is a write-ahead
//! undo log over `rename(2)`, which replaces a name atomically and never writes through one
//! (Gray & Reuter, *Transaction Processing*, 1993, ch. 9–10).

use super::fresh::{create_new, fresh_name};
use super::OutputError;
use std::path::Path;

/// The manifest an output folder keeps: the files the last committed run wrote there, one
/// name per line after its header.
pub const MANIFEST: &str = ".hzd-ndob-manifest";

/// A commit's record, in its staging folder while it moves files.
pub(crate) const RECORD: &str = ".hzd-ndob-commit";

/// Where a commit keeps the previous files it replaces, in its staging folder, until its
/// commit point.
pub(crate) const ASIDE: &str = ".hzd-ndob-previous";

/// The manifest's first line.
const MANIFEST_HEADER: &str = "# hzd-ndob outputs: the files below were written by hzd-ndob and are replaced by its next run into this folder";

/// The record's first line.
const RECORD_HEADER: &str = "# hzd-ndob commit record";

/// The manifest line that names the commit which wrote it.
const ID_PREFIX: &str = "# commit ";

/// A folder's manifest as read.
#[derive(Debug, Default, Clone, PartialEq)]
pub(crate) struct Manifest {
    /// The files it lists.
    pub names: Vec<String>,
    /// The commit that wrote it (none for one written part-way through a commit).
    pub id: Option<String>,
}

/// Whether `name` can be an output's name in a manifest or a record (a plain name).
fn plain(name: &str) -> bool {
    !name.is_empty() && !name.contains('/') && name != "." && name != ".." && !name.starts_with('#')
}

/// Whether anything (a symlink included) is at `p`.
fn exists(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok()
}

/// The manifest of `dir` (`None`: none). A manifest that is a symlink or not a regular file
/// counts as none.
pub(crate) fn read_manifest(dir: &Path) -> Result<Option<Manifest>, OutputError> {
    let p = dir.join(MANIFEST);
    match std::fs::symlink_metadata(&p) {
        Ok(m) if m.is_file() => {}
        Ok(_) => return Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(OutputError::file(&p, e)),
    }
    let text = crate::input::read_text(&p, crate::input::MAX_TEXT_FILE)
        .map_err(|e| OutputError::file(&p, e))?;
    let mut lines = text.lines();
    if lines.next() != Some(MANIFEST_HEADER) {
        return Ok(None);
    }
    let mut m = Manifest::default();
    for l in lines {
        if let Some(id) = l.strip_prefix(ID_PREFIX) {
            m.id = Some(id.to_string());
        } else if plain(l) {
            m.names.push(l.to_string());
        }
    }
    Ok(Some(m))
}

/// Write `text` as the file `name` of `staging` (exclusively) and rename it to `to`.
fn put(staging: &Path, name: &str, text: &str, to: &Path) -> Result<(), OutputError> {
    use std::io::Write;
    let tmp = staging.join(name);
    let _ = std::fs::remove_file(&tmp);
    let mut f = create_new(&tmp).map_err(|e| OutputError::file(&tmp, e))?;
    f.write_all(text.as_bytes())
        .map_err(|e| OutputError::file(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, to).map_err(|e| OutputError::file(to, e))
}

/// Replace `dir`'s manifest by one listing `names` (and naming the commit `id`).
fn write_manifest(
    dir: &Path,
    staging: &Path,
    names: &[String],
    id: Option<&str>,
) -> Result<(), OutputError> {
    let mut text = format!("{MANIFEST_HEADER}\n");
    if let Some(id) = id {
        text.push_str(&format!("{ID_PREFIX}{id}\n"));
    }
    for n in names {
        text.push_str(n);
        text.push('\n');
    }
    put(staging, MANIFEST, &text, &dir.join(MANIFEST))
}

/// What a commit does, as its record says.
#[derive(Debug, Default, PartialEq)]
struct Record {
    id: String,
    /// The manifest before the commit (`None`: there was none).
    previous: Option<Manifest>,
    /// The staged files it moves into place.
    install: Vec<String>,
    /// The previous run's files it removes.
    retire: Vec<String>,
}

impl Record {
    fn text(&self) -> String {
        let mut t = format!("{RECORD_HEADER}\nid {}\n", self.id);
        if let Some(p) = &self.previous {
            t.push_str(&format!("manifest {}\n", p.id.as_deref().unwrap_or("")));
            for n in &p.names {
                t.push_str(&format!("previous {n}\n"));
            }
        }
        for n in &self.install {
            t.push_str(&format!("install {n}\n"));
        }
        for n in &self.retire {
            t.push_str(&format!("retire {n}\n"));
        }
        t
    }

    /// The record in `staging` (`None`: none, or not one this tool wrote).
    fn read(staging: &Path) -> Option<Record> {
        let p = staging.join(RECORD);
        if !std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_file()) {
            return None;
        }
        let text = crate::input::read_text(&p, crate::input::MAX_TEXT_FILE).ok()?;
        let mut lines = text.lines();
        if lines.next() != Some(RECORD_HEADER) {
            return None;
        }
        let mut r = Record::default();
        for l in lines {
            let (key, name) = l.split_once(' ').unwrap_or((l, ""));
            match key {
                "id" => r.id = name.to_string(),
                "manifest" => {
                    r.previous = Some(Manifest {
                        names: Vec::new(),
                        id: (!name.is_empty()).then(|| name.to_string()),
                    })
                }
                _ if !plain(name) => {}
                "previous" => {
                    (r.previous.get_or_insert_with(Manifest::default).names).push(name.into())
                }
                "install" => r.install.push(name.into()),
                "retire" => r.retire.push(name.into()),
                _ => {}
            }
        }
        (!r.id.is_empty()).then_some(r)
    }
}

/// Commit the files staged in `staging` (a folder inside `dir`) as `install`, retiring the
/// previous run's files `retire`, and leave the manifest listing `listed`. `previous` is the
/// manifest before. On an error every previous file is back in place and the manifest as it
/// was; the error says so.
pub(crate) fn run(
    dir: &Path,
    staging: &Path,
    previous: Option<Manifest>,
    install: Vec<String>,
    retire: Vec<String>,
    listed: &[String],
) -> Result<(), OutputError> {
    let rec = Record {
        id: fresh_name(),
        previous,
        install,
        retire,
    };
    put(
        staging,
        ".hzd-ndob-commit.new",
        &rec.text(),
        &staging.join(RECORD),
    )?;
    let undo = |e: OutputError| {
        match roll_back(dir, staging, &rec) {
        Ok(()) => e.with_reason(|r| format!("{r} (nothing changed: the previous outputs are kept)")),
        Err(u) => e.with_reason(|r| {
            format!("{r}; undoing the commit failed too ({u}): the next run into this folder restores the previous outputs")
        }),
    }
    };
    match move_in(dir, staging, &rec, listed) {
        #[cfg(test)]
        Err(e) if faults::killed() => return Err(e),
        r => r.map_err(undo)?,
    }
    // Past the commit point: the record is no longer needed.
    let _ = std::fs::remove_file(staging.join(RECORD));
    Ok(())
}

/// The moves of a commit, up to and including its commit point.
fn move_in(dir: &Path, staging: &Path, rec: &Record, listed: &[String]) -> Result<(), OutputError> {
    let aside = staging.join(ASIDE);
    std::fs::create_dir(&aside).map_err(|e| OutputError::file(&aside, e))?;
    // Until the commit point the manifest lists every file the tool has there, old or new.
    let mut union: Vec<String> = (rec.previous.as_ref()).map_or_else(Vec::new, |m| m.names.clone());
    let new: Vec<String> = (rec.install.iter())
        .filter(|n| !union.contains(n))
        .cloned()
        .collect();
    union.extend(new);
    write_manifest(dir, staging, &union, None)?;
    for n in &rec.retire {
        let from = dir.join(n);
        if exists(&from) {
            faults::step(&from)?;
            std::fs::rename(&from, aside.join(n)).map_err(|e| OutputError::file(&from, e))?;
        }
    }
    for n in &rec.install {
        let to = dir.join(n);
        if exists(&to) {
            faults::step(&to)?;
            std::fs::rename(&to, aside.join(n)).map_err(|e| OutputError::file(&to, e))?;
        }
        faults::step(&to)?;
        std::fs::rename(staging.join(n), &to).map_err(|e| OutputError::file(&to, e))?;
    }
    write_manifest(dir, staging, listed, Some(&rec.id))
}

/// Undo a commit that did not reach its commit point: the previous files back in place, the
/// new ones gone, the manifest as it was.
fn roll_back(dir: &Path, staging: &Path, rec: &Record) -> Result<(), OutputError> {
    let aside = staging.join(ASIDE);
    for n in rec.install.iter().chain(&rec.retire) {
        let (kept, at) = (aside.join(n), dir.join(n));
        if exists(&kept) {
            std::fs::rename(&kept, &at).map_err(|e| OutputError::file(&at, e))?;
        } else if rec.install.contains(n) && !exists(&staging.join(n)) && exists(&at) {
            // Moved in by this commit, with nothing before it at that name.
            std::fs::remove_file(&at).map_err(|e| OutputError::file(&at, e))?;
        }
    }
    match &rec.previous {
        Some(p) => write_manifest(dir, staging, &p.names, p.id.as_deref()),
        None => match std::fs::remove_file(dir.join(MANIFEST)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(OutputError::file(&dir.join(MANIFEST), e))
            }
            _ => Ok(()),
        },
    }
}

/// Finish what a dead writer's commit left in `staging`: undone if it stopped before its
/// commit point, else nothing to do. The caller then removes `staging`.
pub(crate) fn recover(dir: &Path, staging: &Path) -> Result<(), OutputError> {
    let Some(rec) = Record::read(staging) else {
        return Ok(());
    };
    let done = read_manifest(dir)?.is_some_and(|m| m.id.as_deref() == Some(rec.id.as_str()));
    if done {
        return Ok(());
    }
    roll_back(dir, staging, &rec).map_err(|e| {
        e.with_reason(|r| {
            format!("{r} (restoring the previous outputs after a run was killed during its commit)")
        })
    })
}

/// Faults injected into a commit's moves, for the tests: the `k`-th move fails (as a full disk
/// or a vanished folder would), or the process "dies" there (no undo: the next writer's
/// [`recover`] must).
pub(crate) mod faults {
    use super::OutputError;
    use std::cell::Cell;
    use std::path::Path;

    thread_local! {
        static AT: Cell<Option<(usize, bool)>> = const { Cell::new(None) };
        static KILLED: Cell<bool> = const { Cell::new(false) };
    }

    /// Make the `k`-th move (from 0) of this thread's next commit fail, as an error or as a
    /// kill.
    #[cfg(test)]
    pub fn fail_at(k: usize, kill: bool) {
        AT.with(|a| a.set(Some((k, kill))));
        KILLED.with(|c| c.set(false));
    }

    /// Whether the injected fault was a kill.
    #[cfg(test)]
    pub fn killed() -> bool {
        KILLED.with(|c| c.get())
    }

    /// Before each move.
    pub fn step(at: &Path) -> Result<(), OutputError> {
        if !cfg!(test) {
            return Ok(());
        }
        match AT.with(|a| a.get()) {
            Some((0, kill)) => {
                AT.with(|a| a.set(None));
                KILLED.with(|c| c.set(kill));
                Err(OutputError::file(at, "injected fault"))
            }
            Some((k, kill)) => {
                AT.with(|a| a.set(Some((k - 1, kill))));
                Ok(())
            }
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_reads_back_as_written() {
        let d = std::env::temp_dir().join(format!("hzd-ndob-record-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let m = |names: &[&str], id: Option<&str>| Manifest {
            names: names.iter().map(|n| n.to_string()).collect(),
            id: id.map(String::from),
        };
        for previous in [None, Some(m(&[], None)), Some(m(&["a.csv"], Some("y")))] {
            let r = Record {
                id: "x1".into(),
                previous,
                install: vec!["b.png".into(), "c d.json".into()],
                retire: vec!["a.csv".into()],
            };
            std::fs::write(d.join(RECORD), r.text()).unwrap();
            assert_eq!(Record::read(&d), Some(r));
        }
        std::fs::write(d.join(RECORD), "id x\n").unwrap();
        assert_eq!(Record::read(&d), None);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
