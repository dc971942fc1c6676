//! The output folder against arbitrary contents: the bytes are split (at 0) into a manifest's
//! text, then names planted as files (or, after a byte 1, as symlinks to a file outside), then
//! the outputs a run writes. Whatever they are, the file outside is never written, a file at a
//! name no planted manifest of the tool's lists is never changed, and a commit that succeeds
//! leaves every output whole. (`tests/output_properties.rs` runs the same properties in CI on
//! generated cases.)
#![no_main]
use hzd_ndob::output::{OutputDir, LOCK, MANIFEST, STAGING_PREFIX};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

/// A planted name the fuzzer gave, if it is a plain file name.
fn plain(b: &[u8]) -> Option<String> {
    let s = std::str::from_utf8(b).ok()?;
    (!s.is_empty() && s.len() < 64 && !s.contains('/') && s != "." && s != "..")
        .then(|| s.to_string())
}

fuzz_target!(|data: &[u8]| {
    let mut parts = data.split(|&b| b == 0);
    let manifest = parts.next().unwrap_or_default();
    let work = std::env::temp_dir().join(format!("hzd-ndob-fuzz-outputs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    let dir = work.join("out");
    std::fs::create_dir_all(&dir).unwrap();
    let victim = work.join("victim");
    std::fs::write(&victim, "precious").unwrap();
    std::fs::write(dir.join(MANIFEST), manifest).unwrap();
    let text = String::from_utf8_lossy(manifest);
    let mut lines = text.lines();
    let ours = lines
        .next()
        .is_some_and(|l| l.starts_with("# hzd-ndob outputs:"));
    let claimed: Vec<String> = if ours {
        lines.map(String::from).collect()
    } else {
        Vec::new()
    };
    let mut outputs = Vec::new();
    for p in parts {
        let (link, name) = match p.split_first() {
            Some((1, rest)) => (true, rest),
            Some((2, rest)) => {
                // Outputs have their own names, never the tool's bookkeeping's.
                outputs.extend(plain(rest).filter(|n| !n.starts_with(".hzd-ndob")));
                continue;
            }
            _ => (false, p),
        };
        let Some(name) = plain(name) else { continue };
        let at = dir.join(&name);
        if std::fs::symlink_metadata(&at).is_ok() {
            continue;
        }
        if link {
            let _ = std::os::unix::fs::symlink(&victim, &at);
        } else {
            let _ = std::fs::write(&at, "mine");
        }
    }
    let snapshot = |d: &Path| -> Vec<(String, Option<Vec<u8>>)> {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| {
                let bytes = std::fs::symlink_metadata(e.path())
                    .ok()
                    .filter(|m| m.is_file())
                    .and_then(|_| std::fs::read(e.path()).ok());
                (e.file_name().to_string_lossy().into_owned(), bytes)
            })
            .collect();
        v.sort();
        v
    };
    let before = snapshot(&dir);
    if let Ok(mut o) = OutputDir::create(&dir) {
        for n in &outputs {
            let _ = std::fs::write(o.file(n), format!("new {n}"));
        }
        if o.commit().is_ok() {
            for n in &outputs {
                let got = std::fs::read(dir.join(n)).ok();
                assert_eq!(got, Some(format!("new {n}").into_bytes()), "{n}");
            }
        }
    }
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
    let after = snapshot(&dir);
    for (name, was) in &before {
        let tools = name == MANIFEST || name == LOCK || name.starts_with(STAGING_PREFIX);
        if !tools && !claimed.contains(name) {
            assert!(
                after.contains(&(name.clone(), was.clone())),
                "{name} changed"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&work);
});
