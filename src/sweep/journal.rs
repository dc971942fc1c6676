//! A sweep's rows as they finish ([`Journal`]: `runs.partial.csv` in the output folder), one
//! line each, written and flushed as each run ends, so that an interrupted sweep goes on where
//! it stopped (`hzd-ndob sweep --resume`) and gives the table an uninterrupted one gives.

use super::{fingerprint, Shard, Sweep, SweepError};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The first line of a journal: what it is and which sweep and shard wrote it.
fn magic(sweep: &Sweep, shard: Shard) -> String {
    format!(
        "# hzd-ndob sweep journal 1: sweep {}, fingerprint {}, shard {}/{}, {} runs",
        sweep.name(),
        sweep.fingerprint(),
        shard.index,
        shard.count,
        sweep.len()
    )
}

/// A row's check: a hash of its cells (a line cut short, or edited, does not match).
fn row_hash(row: &[String]) -> String {
    let cells: Vec<&str> = row.iter().map(String::as_str).collect();
    fingerprint(&cells)
}

/// The rows of a sweep written as they finish; see the module.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: Mutex<std::fs::File>,
}

/// What [`Journal::open`] found to go on from.
#[derive(Debug, Default)]
pub struct Resumed {
    /// The verified rows, by run index.
    pub rows: BTreeMap<usize, Vec<String>>,
    /// Lines that did not verify (cut short by the interruption, or edited): their runs are
    /// run again.
    pub dropped: usize,
}

impl Journal {
    /// The journal of `shard` of a sweep writing into `dir`.
    pub fn path(dir: &Path, shard: Shard) -> PathBuf {
        if shard == Shard::ALL {
            dir.join("runs.partial.csv")
        } else {
            dir.join(format!(
                "runs.shard-{}-of-{}.partial.csv",
                shard.index, shard.count
            ))
        }
    }

    /// Start the journal at `path` afresh, or with `resume` go on from the one there (none
    /// there: from the start). Its rows that verify — the same sweep and input files (the first
    /// line's fingerprint), a run of this shard given once, the row's hash — are returned; a
    /// journal of another sweep or shard is refused.
    pub fn open(
        path: &Path,
        sweep: &Sweep,
        shard: Shard,
        resume: bool,
    ) -> Result<(Journal, Resumed), SweepError> {
        let file_err = |e: std::io::Error| SweepError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let head = magic(sweep, shard);
        let mut found = Resumed::default();
        if resume && path.exists() {
            if !std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file()) {
                return Err(SweepError::File {
                    path: path.display().to_string(),
                    message: "is not a regular file (a symlink, a folder): not a journal this tool wrote; remove it or run without --resume".into(),
                });
            }
            // (Lossy: a kill can cut a character in two.)
            let bytes = std::fs::read(path).map_err(file_err)?;
            if bytes.iter().all(u8::is_ascii_whitespace) {
                return Err(SweepError::File {
                    path: path.display().to_string(),
                    message: "is empty: it records no run to resume (this tool writes its first line before any run); remove it, or run without --resume to start afresh".into(),
                });
            }
            let text = String::from_utf8_lossy(&bytes);
            let mut lines = text.split_inclusive('\n');
            let first = lines.next().unwrap_or("").trim_end();
            if first != head {
                return Err(SweepError::File {
                    path: path.display().to_string(),
                    message: format!(
                        "this interrupted sweep is not the one asked for (its first line is not \"{head}\"): the sweep, its scenario, model or gait files changed, or another --shard wrote it; remove it or run without --resume"
                    ),
                });
            }
            let range = shard.range(sweep.len());
            let width = sweep.columns().len();
            for line in lines {
                // A line the interruption cut short has no newline yet.
                let ok = line.ends_with('\n').then(|| {
                    let mut r = csv::ReaderBuilder::new()
                        .has_headers(false)
                        .flexible(true)
                        .from_reader(line.as_bytes());
                    let rec = r.records().next()?.ok()?;
                    let mut cells: Vec<String> = rec.iter().map(String::from).collect();
                    if cells.len() != width + 1 {
                        return None;
                    }
                    let hash = cells.remove(0);
                    let i = cells[0].parse::<usize>().ok()?;
                    (hash == row_hash(&cells)
                        && cells[0] == i.to_string()
                        && range.contains(&i)
                        && !found.rows.contains_key(&i))
                    .then_some((i, cells))
                });
                match ok.flatten() {
                    Some((i, row)) => {
                        found.rows.insert(i, row);
                    }
                    None => found.dropped += 1,
                }
            }
        }
        // The journal is rewritten with the verified rows only, so a cut line never stays.
        // Written under a fresh name and renamed over the old one: never through a symlink
        // planted at the journal's name (the rename replaces the link itself).
        let mut text = format!("{head}\n");
        for row in found.rows.values() {
            text.push_str(&line(row));
        }
        let tmp = path.with_file_name(format!("{}-journal", crate::output::fresh_name()));
        let mut f = crate::output::create_new(&tmp).map_err(file_err)?;
        f.write_all(text.as_bytes()).map_err(file_err)?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            file_err(e)
        })?;
        Ok((
            Journal {
                path: path.to_path_buf(),
                file: Mutex::new(f),
            },
            found,
        ))
    }

    /// Write a finished run's row (with its hash) and flush it to the file.
    pub fn record(&self, row: &[String]) -> std::io::Result<()> {
        let text = line(row);
        let mut f = self
            .file
            .lock()
            .map_err(|_| std::io::Error::other("the journal's lock was poisoned"))?;
        f.write_all(text.as_bytes())?;
        f.flush()
    }

    /// The sweep is complete and its table written: remove the journal.
    pub fn finish(self) -> std::io::Result<()> {
        drop(self.file);
        std::fs::remove_file(&self.path)
    }
}

/// A journal line: the row's hash, then its cells (CSV, quoted where needed).
fn line(row: &[String]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let hash = row_hash(row);
    let _ = w.write_record(std::iter::once(hash.as_str()).chain(row.iter().map(String::as_str)));
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}
