//! One writer per output folder: locks on the bytes of the folder's lock file ([`LOCK`]).
//!
//! Linux's open-file-description locks (`fcntl(F_OFD_SETLK)`, Linux ≥ 3.15; on NFS they are
//! the server's POSIX locks, so they hold across the machines of a cluster). Byte 0 is the
//! run's lock: a run that replaces the folder's outputs holds it exclusively, runs that add to
//! them (a sweep's shards, their merge) hold it shared. Byte 1 is held exclusively for the
//! few milliseconds of a commit, so commits never interleave and a commit record found while
//! holding it belongs to a writer that died ([`super::commit`]). Byte `2 + i` is shard `i`'s,
//! so one shard never runs twice at once. The locks go when the process does, however it ends.
//! Elsewhere than Linux there is no lock (documented in `docs/validation.md`).

use super::OutputError;
#[cfg(target_os = "linux")]
use std::io::{Read, Seek, Write};
#[cfg(target_os = "linux")]
use std::os::fd::AsRawFd;
#[cfg(target_os = "linux")]
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// The lock file an output folder keeps (its content says who wrote it last, for the error a
/// second writer gets).
pub const LOCK: &str = ".hzd-ndob-lock";

/// How a writer uses a folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// It replaces the folder's outputs (a run, a whole sweep): the only writer.
    Replacing,
    /// It adds to them (a sweep's shard `slot`, or the merge with `None`): beside others of
    /// its kind, never beside a replacing writer or the same shard.
    Adding {
        /// The shard's index, if a shard.
        slot: Option<u64>,
    },
}

/// A folder's locks as one writer holds them (released when dropped).
#[derive(Debug)]
pub struct FolderLock {
    #[cfg(target_os = "linux")]
    file: std::fs::File,
}

/// The commit's lock, held while it lives.
#[derive(Debug)]
pub struct CommitGuard<'a> {
    #[cfg(target_os = "linux")]
    lock: &'a FolderLock,
    #[cfg(not(target_os = "linux"))]
    _lock: std::marker::PhantomData<&'a FolderLock>,
}

impl FolderLock {
    /// Whether this platform has the locks (else a commit record is judged abandoned only by
    /// its pid on this machine).
    pub const WORKS: bool = cfg!(target_os = "linux");

    /// Take `role`'s locks on `dir` (which exists), without waiting: a folder another run is
    /// writing into is an error that says so.
    pub fn take(dir: &Path, role: Role) -> Result<Self, OutputError> {
        take_locks(dir, role)
    }

    /// Wait for the commit lock (another writer's commit takes milliseconds).
    pub fn commit(&self) -> Result<CommitGuard<'_>, OutputError> {
        commit_lock(self)
    }
}

// The locks on Linux.

/// `fcntl(cmd)` with an OFD lock of `kind` on the byte `start`.
#[cfg(target_os = "linux")]
fn ofd(
    file: &std::fs::File,
    cmd: libc::c_int,
    kind: libc::c_int,
    start: u64,
) -> std::io::Result<()> {
    // SAFETY: `flock` is plain data; zeroed is a valid value (and l_pid must be 0 for OFD
    // locks).
    let mut fl: libc::flock = unsafe { std::mem::zeroed() };
    fl.l_type = kind as libc::c_short;
    fl.l_whence = libc::SEEK_SET as libc::c_short;
    fl.l_start = start as libc::off_t;
    fl.l_len = 1;
    loop {
        // SAFETY: a valid descriptor and a valid `flock` that outlives the call.
        let r = unsafe { libc::fcntl(file.as_raw_fd(), cmd, &mut fl) };
        if r != -1 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

#[cfg(target_os = "linux")]
fn busy(e: &std::io::Error) -> bool {
    matches!(e.raw_os_error(), Some(libc::EAGAIN) | Some(libc::EACCES))
}

/// Open the lock file (never through a symlink, only a regular file; O_NONBLOCK so a
/// FIFO planted there does not block the open).
#[cfg(target_os = "linux")]
fn open(path: &Path) -> Result<std::fs::File, OutputError> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| OutputError::file(path, format!("cannot open the folder's lock: {e}")))?;
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return Err(OutputError::file(
            path,
            "is not a regular file: move it away",
        ));
    }
    Ok(file)
}

/// Whether `file` is still the file at `path` (a writer that gives up removes the lock
/// file while holding it).
#[cfg(target_os = "linux")]
fn still_there(file: &std::fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::symlink_metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(target_os = "linux")]
fn take_locks(dir: &Path, role: Role) -> Result<FolderLock, OutputError> {
    let path = dir.join(LOCK);
    let mut tries = 0;
    loop {
        let file = open(&path)?;
        lock(dir, &path, &file, role)?;
        if still_there(&file, &path) {
            return Ok(FolderLock { file });
        }
        tries += 1;
        if tries > 100 {
            return Err(OutputError::file(
                &path,
                "keeps being replaced: is another program removing it?",
            ));
        }
    }
}

/// Take `role`'s locks on the open lock file.
#[cfg(target_os = "linux")]
fn lock(dir: &Path, path: &Path, file: &std::fs::File, role: Role) -> Result<(), OutputError> {
    let in_use = |what: &str| {
        let mut f = file;
        let mut who = String::new();
        let _ = f.read_to_string(&mut who);
        let who: String = who.chars().filter(|c| !c.is_control()).take(200).collect();
        OutputError::file(
            dir,
            format!(
                "another hzd-ndob run is writing into this folder{what}{}: wait for it to finish or give another folder",
                if who.is_empty() { String::new() } else { format!(" ({who})") }
            ),
        )
    };
    let kind = match role {
        Role::Replacing => libc::F_WRLCK,
        Role::Adding { .. } => libc::F_RDLCK,
    };
    if let Err(e) = ofd(file, libc::F_OFD_SETLK, kind, 0) {
        return Err(if busy(&e) {
            in_use("")
        } else {
            OutputError::file(path, format!("cannot lock the folder: {e}"))
        });
    }
    if let Role::Adding { slot: Some(i) } = role {
        match ofd(file, libc::F_OFD_SETLK, libc::F_WRLCK, 2 + i) {
            Ok(()) => {}
            Err(e) if busy(&e) => return Err(in_use(&format!(" as shard {i}"))),
            Err(e) => {
                return Err(OutputError::file(
                    path,
                    format!("cannot lock the folder: {e}"),
                ))
            }
        }
    }
    // Who holds it, for a second writer's message (best effort: shards overwrite it).
    let mut f = file;
    if f.set_len(0).is_ok() && f.rewind().is_ok() {
        let _ = write!(
            f,
            "pid {} on host {}",
            std::process::id(),
            super::fresh::host_name()
        );
    }
    Ok(())
}

#[cfg(target_os = "linux")]
fn commit_lock(lock: &FolderLock) -> Result<CommitGuard<'_>, OutputError> {
    ofd(&lock.file, libc::F_OFD_SETLKW, libc::F_WRLCK, 1).map_err(|e| {
        OutputError::file(
            Path::new(LOCK),
            format!("cannot lock the folder for the commit: {e}"),
        )
    })?;
    Ok(CommitGuard { lock })
}

#[cfg(target_os = "linux")]
impl Drop for CommitGuard<'_> {
    fn drop(&mut self) {
        let _ = ofd(&self.lock.file, libc::F_OFD_SETLK, libc::F_UNLCK, 1);
    }
}

// Elsewhere: none.

#[cfg(not(target_os = "linux"))]
fn take_locks(_dir: &Path, _role: Role) -> Result<FolderLock, OutputError> {
    Ok(FolderLock {})
}

#[cfg(not(target_os = "linux"))]
fn commit_lock(_lock: &FolderLock) -> Result<CommitGuard<'_>, OutputError> {
    Ok(CommitGuard {
        _lock: std::marker::PhantomData,
    })
}
