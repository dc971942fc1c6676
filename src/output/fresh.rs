//! Fresh names no other process can guess, and files created exclusively: the two facts every
//! file the tool writes rests on (nothing planted at a name beforehand is ever written through).

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The prefix of the staging folders and temporary files this crate writes.
pub const STAGING_PREFIX: &str = ".hzd-ndob-writing-";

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

/// This machine's host name ("" when unknown).
pub(crate) fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().chars().filter(|c| !c.is_control()).collect())
        .unwrap_or_default()
}

/// This machine's tag in staging names: 8 hex digits of a hash of its host name (`x` when the
/// name is unknown), so that a folder shared between machines (one `--out` for the shards of a
/// cluster job) never has a live run's staging folder judged orphaned by another machine.
pub(crate) fn host_tag() -> String {
    use std::hash::{Hash, Hasher};
    let name = host_name();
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

/// Whether anything (a symlink included) is at `p`.
pub(crate) fn exists(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok()
}
