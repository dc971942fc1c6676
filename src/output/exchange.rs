//! A commit as one atomic step, where the folder allows it: the new outputs, and a hard link
//! of everything else the folder holds (your files, the lock, a sweep's journal), are put
//! together in a sibling folder beside it, and the two folders trade places in one
//! `renameat2(RENAME_EXCHANGE)` (Linux ≥ 3.15; Linux man page rename(2)). Whatever happens,
//! a reader of the folder sees either the previous outputs whole or the new ones whole; the
//! sibling, which then holds the previous outputs, is removed.
//!
//! Where it does not apply (not Linux; a sweep's shards, which share the folder; the folder
//! is a symlink, a mount point, or holds a folder, or has extended attributes such as ACLs that
//! a new folder would not carry; its parent cannot be written; the file system refuses the
//! exchange), the caller falls back to the undo log of [`super::commit`], whose kill window is
//! closed by the next writer. What the exchange moves is the folder's inode: a shell whose
//! working folder it was sees it empty afterwards (`cd .` again), and its owner and mode are
//! copied to the new one.
#![cfg(target_os = "linux")]

use super::faults;
use super::fresh::{create_new, exists, fresh_name, STAGING_PREFIX};
use super::lock::LOCK;
use super::manifest::{read_manifest, MANIFEST};
use super::OutputError;
use std::path::{Path, PathBuf};

/// Whether `a` and `b` are one file (two names of one inode; neither followed if a symlink).
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::symlink_metadata(a), std::fs::symlink_metadata(b)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// The entries of `dir` other than the staging folder `own`, `MANIFEST` and the names in
/// `gone` (replaced or retired by the commit): what the new folder must keep.
fn kept_entries(dir: &Path, own: &Path, gone: &[String]) -> Option<Vec<String>> {
    let own = own.file_name()?.to_string_lossy().into_owned();
    let mut kept = Vec::new();
    for e in std::fs::read_dir(dir).ok()? {
        let name = e.ok()?.file_name().to_string_lossy().into_owned();
        if name != own && name != MANIFEST && !gone.contains(&name) {
            kept.push(name);
        }
    }
    Some(kept)
}

/// Where the exchange applies: the sibling folder's path and the entries to keep (`None`: use
/// the undo log).
pub(crate) fn plan(dir: &Path, staging: &Path, gone: &[String]) -> Option<(PathBuf, Vec<String>)> {
    if !faults::exchange_enabled() {
        return None;
    }
    let meta = std::fs::symlink_metadata(dir).ok()?;
    let name = dir.file_name()?;
    if !meta.is_dir() || name == ".." {
        return None;
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    {
        use std::os::unix::fs::MetadataExt;
        if std::fs::symlink_metadata(parent).ok()?.dev() != meta.dev() || has_attributes(dir) {
            return None;
        }
    }
    let kept = kept_entries(dir, staging, gone)?;
    // A folder cannot be hard-linked: one inside (yours, or another run's staging) stays put.
    let folder = |n: &String| std::fs::symlink_metadata(dir.join(n)).map_or(true, |m| m.is_dir());
    if kept.iter().any(folder) {
        return None;
    }
    Some((parent.join(fresh_name()), kept))
}

/// Whether `dir` has extended attributes the new folder would not carry (ACLs, user
/// attributes; an SELinux label is given to the new folder by its parent as to the old).
fn has_attributes(dir: &Path) -> bool {
    use std::os::unix::ffi::OsStrExt;
    let Ok(c) = std::ffi::CString::new(dir.as_os_str().as_bytes()) else {
        return true;
    };
    let mut buf = vec![0u8; 4096];
    // SAFETY: a valid C string and a buffer of the length given.
    let n = unsafe { libc::llistxattr(c.as_ptr(), buf.as_mut_ptr().cast(), buf.len()) };
    if n < 0 {
        // ENOTSUP: the file system has none.
        return std::io::Error::last_os_error().raw_os_error() != Some(libc::ENOTSUP);
    }
    (buf[..n as usize].split(|&b| b == 0))
        .any(|a| !a.is_empty() && a != b"security.selinux".as_slice())
}

/// Trade the folders `a` and `b`, atomically.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let c =
        |p: &Path| std::ffi::CString::new(p.as_os_str().as_bytes()).map_err(std::io::Error::other);
    let (a, b) = (c(a)?, c(b)?);
    // SAFETY: two valid C strings, paths relative to the working folder.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            a.as_ptr(),
            libc::AT_FDCWD,
            b.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The commit by exchange: `sibling` (from [`plan`]) made and filled with the staged files
/// `install`, hard links of `kept` and the manifest `manifest`, then traded with `dir`.
/// `Ok(true)`: committed; `Ok(false)`: it could not be prepared or the exchange was refused,
/// nothing changed and the sibling is gone (use the undo log). An `Err` only from an injected
/// kill (the tests).
pub(crate) fn run(
    dir: &Path,
    staging: &Path,
    (sibling, kept): (PathBuf, Vec<String>),
    install: &[String],
    manifest: &str,
) -> Result<bool, OutputError> {
    match prepare(dir, staging, &sibling, &kept, install, manifest).and_then(|()| {
        faults::step(dir)?;
        exchange(&sibling, dir).map_err(|e| OutputError::file(dir, e))
    }) {
        Ok(()) => {}
        #[cfg(test)]
        Err(e) if faults::killed() => return Err(e),
        Err(_) => {
            retire(dir, staging, &sibling);
            return Ok(false);
        }
    }
    // Past the commit point: the sibling holds the previous outputs. (A kill injected here
    // leaves it for the next writer.)
    #[cfg(test)]
    if let Err(e) = faults::step(dir) {
        if faults::killed() {
            return Err(e);
        }
    }
    retire(dir, staging, &sibling);
    Ok(true)
}

/// Fill the sibling folder: made with the folder's owner and mode, the lock linked first (so
/// that [`recover`] knows it for this folder's), the kept entries linked, the staged files
/// linked, the manifest written.
fn prepare(
    dir: &Path,
    staging: &Path,
    sibling: &Path,
    kept: &[String],
    install: &[String],
    manifest: &str,
) -> Result<(), OutputError> {
    use std::io::Write;
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    fn err(p: &Path) -> impl Fn(std::io::Error) -> OutputError + '_ {
        move |e| OutputError::file(p, e)
    }
    faults::step(sibling)?;
    std::fs::create_dir(sibling).map_err(err(sibling))?;
    let meta = std::fs::symlink_metadata(dir).map_err(err(dir))?;
    let new = std::fs::symlink_metadata(sibling).map_err(err(sibling))?;
    if (new.uid(), new.gid()) != (meta.uid(), meta.gid()) {
        std::os::unix::fs::chown(sibling, Some(meta.uid()), Some(meta.gid()))
            .map_err(err(sibling))?;
    }
    let mode = std::fs::Permissions::from_mode(meta.mode() & 0o7777);
    std::fs::set_permissions(sibling, mode).map_err(err(sibling))?;
    let mut links: Vec<(PathBuf, &String)> = Vec::new();
    let lock = LOCK.to_string();
    links.extend(
        kept.iter()
            .filter(|n| **n == lock)
            .map(|n| (dir.join(n), n)),
    );
    links.extend(
        kept.iter()
            .filter(|n| **n != lock)
            .map(|n| (dir.join(n), n)),
    );
    links.extend(install.iter().map(|n| (staging.join(n), n)));
    for (from, name) in links {
        faults::step(&from)?;
        std::fs::hard_link(&from, sibling.join(name)).map_err(err(&from))?;
    }
    let p = sibling.join(MANIFEST);
    faults::step(&p)?;
    let mut f = create_new(&p).map_err(err(&p))?;
    f.write_all(manifest.as_bytes()).map_err(err(&p))
}

/// Empty and remove the sibling folder `sibling` of `dir`, before the exchange (the new
/// outputs staged in `staging`, never shown) or after it (the previous outputs): the tool's
/// files and names of files `dir` or `staging` also has go; anything else (a file made in the
/// folder during the commit) is moved back into `dir`, or left where it is if `dir` has that
/// name.
fn retire(dir: &Path, staging: &Path, sibling: &Path) {
    let listed = read_manifest(sibling)
        .ok()
        .flatten()
        .map_or_else(Vec::new, |m| m.names);
    let Ok(entries) = std::fs::read_dir(sibling) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let (p, at) = (e.path(), dir.join(&name));
        let is_dir = std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_dir());
        if is_dir && name.starts_with(STAGING_PREFIX) {
            let _ = std::fs::remove_dir_all(&p);
        } else if !is_dir
            && (same_file(&p, &at)
                || same_file(&p, &staging.join(&name))
                || name == MANIFEST
                || listed.contains(&name))
        {
            let _ = std::fs::remove_file(&p);
        } else if !exists(&at) {
            let _ = std::fs::rename(&p, &at);
        }
    }
    let _ = std::fs::remove_dir(sibling);
}

/// Remove what a writer killed during an exchange left beside `dir`: the sibling `name`
/// (named by the dead writer's record in its staging folder `staging`, or by the manifest of
/// the commit that went through), if it is a folder and this folder's (it holds this folder's
/// lock, or nothing).
pub(crate) fn recover(dir: &Path, staging: &Path, name: &str) {
    if !name.starts_with(STAGING_PREFIX) || name.contains('/') {
        return;
    }
    let sibling = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.join(name),
        _ => Path::new(name).to_path_buf(),
    };
    if !std::fs::symlink_metadata(&sibling).is_ok_and(|m| m.is_dir()) {
        return;
    }
    let empty = std::fs::read_dir(&sibling).is_ok_and(|mut r| r.next().is_none());
    if empty || same_file(&sibling.join(LOCK), &dir.join(LOCK)) {
        retire(dir, staging, &sibling);
    }
}
