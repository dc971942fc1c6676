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
//!
//! Where the folder allows it, a run that replaces the outputs commits instead by one exchange
//! of the folder with a sibling that holds the new outputs ([`super::exchange`]): one atomic
//! step, with no window at all; the record then only names that sibling, for the clean-up.

use super::faults;
use super::fresh::{create_new, exists, fresh_name};
use super::manifest::{manifest_text, plain, read_manifest, Manifest, MANIFEST};
use super::OutputError;
use std::path::Path;

/// A commit's record, in its staging folder while it moves files.
pub(crate) const RECORD: &str = ".hzd-ndob-commit";

/// Where a commit keeps the previous files it replaces, in its staging folder, until its
/// commit point.
pub(crate) const ASIDE: &str = ".hzd-ndob-previous";

/// The record's first line.
const RECORD_HEADER: &str = "# hzd-ndob commit record";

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
    let text = manifest_text(names, id, None);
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
    /// The sibling folder of its exchange, if it tries one.
    exchange: Option<String>,
}

impl Record {
    fn text(&self) -> String {
        let mut t = format!("{RECORD_HEADER}\nid {}\n", self.id);
        if let Some(x) = &self.exchange {
            t.push_str(&format!("exchange {x}\n"));
        }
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
                "exchange" => r.exchange = Some(name.to_string()),
                "manifest" => {
                    r.previous = Some(Manifest {
                        id: (!name.is_empty()).then(|| name.to_string()),
                        ..Manifest::default()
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
/// manifest before. With `exchange` (a run that replaces the outputs) the commit is one
/// exchange of folders where the folder allows it ([`super::exchange`]), else the undo log.
/// On an error every previous file is back in place and the manifest as it was; the error
/// says so.
pub(crate) fn run(
    dir: &Path,
    staging: &Path,
    previous: Option<Manifest>,
    (install, retire): (Vec<String>, Vec<String>),
    listed: &[String],
    exchange: bool,
) -> Result<(), OutputError> {
    #[cfg(target_os = "linux")]
    let plan = exchange
        .then(|| {
            let gone: Vec<String> = install.iter().chain(&retire).cloned().collect();
            super::exchange::plan(dir, staging, &gone)
        })
        .flatten();
    #[cfg(not(target_os = "linux"))]
    let plan: Option<(std::path::PathBuf, Vec<String>)> = {
        let _ = exchange; // (no exchange elsewhere than Linux)
        None
    };
    let rec = Record {
        id: fresh_name(),
        previous,
        install,
        retire,
        exchange: (plan.as_ref()).and_then(|(p, _)| Some(p.file_name()?.to_string_lossy().into())),
    };
    put(
        staging,
        ".hzd-ndob-commit.new",
        &rec.text(),
        &staging.join(RECORD),
    )?;
    #[cfg(target_os = "linux")]
    if let Some(plan) = plan {
        let text = manifest_text(listed, Some(&rec.id), rec.exchange.as_deref());
        if super::exchange::run(dir, staging, plan, &rec.install, &text)? {
            return Ok(());
        }
    }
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
    #[cfg(target_os = "linux")]
    if let Some(x) = &rec.exchange {
        super::exchange::recover(dir, staging, x);
    }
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
            retired: None,
        };
        for previous in [None, Some(m(&[], None)), Some(m(&["a.csv"], Some("y")))] {
            let r = Record {
                id: "x1".into(),
                previous,
                install: vec!["b.png".into(), "c d.json".into()],
                retire: vec!["a.csv".into()],
                exchange: Some(format!("{}x", super::super::STAGING_PREFIX)),
            };
            std::fs::write(d.join(RECORD), r.text()).unwrap();
            assert_eq!(Record::read(&d), Some(r));
        }
        std::fs::write(d.join(RECORD), "id x\n").unwrap();
        assert_eq!(Record::read(&d), None);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
