//! An output folder's manifest ([`MANIFEST`]): the files the last committed run wrote there,
//! which are the only files a later run replaces or removes.

use super::OutputError;
use std::path::Path;

/// The manifest an output folder keeps: the files the last committed run wrote there, one
/// name per line after its header.
pub const MANIFEST: &str = ".hzd-ndob-manifest";

/// The manifest's first line.
const MANIFEST_HEADER: &str = "# hzd-ndob outputs: the files below were written by hzd-ndob and are replaced by its next run into this folder";

/// The manifest line that names the commit which wrote it.
const ID_PREFIX: &str = "# commit ";

/// The manifest line that names the folder beside it which held the previous outputs, after a
/// commit by exchange (removed by then, unless the writer was killed just after the exchange).
const RETIRED_PREFIX: &str = "# retired ";

/// A folder's manifest as read.
#[derive(Debug, Default, Clone, PartialEq)]
pub(crate) struct Manifest {
    /// The files it lists.
    pub names: Vec<String>,
    /// The commit that wrote it (none for one written part-way through a commit).
    pub id: Option<String>,
    /// The sibling folder its commit by exchange retired (see [`RETIRED_PREFIX`]).
    pub retired: Option<String>,
}

/// Whether `name` can be an output's name in a manifest or a record (a plain name).
pub(crate) fn plain(name: &str) -> bool {
    !name.is_empty() && !name.contains('/') && name != "." && name != ".." && !name.starts_with('#')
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
        } else if let Some(name) = l.strip_prefix(RETIRED_PREFIX) {
            m.retired = Some(name.to_string());
        } else if plain(l) {
            m.names.push(l.to_string());
        }
    }
    Ok(Some(m))
}

/// A manifest's text: listing `names`, naming the commit `id` and the folder it `retired`.
pub(crate) fn manifest_text(names: &[String], id: Option<&str>, retired: Option<&str>) -> String {
    let mut text = format!("{MANIFEST_HEADER}\n");
    if let Some(id) = id {
        text.push_str(&format!("{ID_PREFIX}{id}\n"));
    }
    if let Some(r) = retired {
        text.push_str(&format!("{RETIRED_PREFIX}{r}\n"));
    }
    for n in names {
        text.push_str(n);
        text.push('\n');
    }
    text
}
