//! Property tests of the output folder (issue 32): whatever a folder holds before a run — files
//! of the user's at output names, symlinks to a file outside, folders, a planted or damaged
//! manifest, a lock or a staging folder planted at the tool's names — and whatever the run
//! writes, the tool changes only the files a manifest of its own listed, never writes through
//! a symlink, leaves no staging folder, and after a commit every output is there, whole.
//! And a name that becomes a path (`limits::check_name`) is always one plain file name.
//!
//! Seeded as `tests/properties.rs` (`HZD_NDOB_PROPTEST_SEED`, `HZD_NDOB_PROPTEST_CASES`).

#![cfg(unix)]

mod common;

use hzd_ndob::output::{OutputDir, LOCK, MANIFEST, STAGING_PREFIX};
use proptest::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The names a case plants or writes: outputs, a file of the user's, the tool's bookkeeping.
const NAMES: [&str; 9] = [
    "summary.json",
    "timeseries.csv",
    "fig.png",
    "runs.csv",
    "notes.txt",
    MANIFEST,
    LOCK,
    "runs.partial.csv",
    ".hzd-ndob-writing-1-planted-0-0",
];

/// The outputs a run may write.
const OUTPUTS: [&str; 4] = ["summary.json", "timeseries.csv", "fig.png", "runs.csv"];

/// What is planted at a name.
#[derive(Debug, Clone)]
enum Planted {
    File(u8),
    /// A symlink to the victim outside the folder.
    Link,
    Folder,
}

/// The manifest planted, if any: with the tool's header or not, and the names it lists.
#[derive(Debug, Clone)]
struct PlantedManifest {
    header: bool,
    listed: Vec<usize>,
}

#[derive(Debug, Clone)]
struct Case {
    planted: Vec<(usize, Planted)>,
    manifest: Option<PlantedManifest>,
    staged: Vec<usize>,
    adding: bool,
}

fn planted() -> impl Strategy<Value = Planted> {
    prop_oneof![
        any::<u8>().prop_map(Planted::File),
        Just(Planted::Link),
        Just(Planted::Folder),
    ]
}

fn case() -> impl Strategy<Value = Case> {
    (
        proptest::collection::vec((0..NAMES.len(), planted()), 0..6),
        proptest::option::of(
            (
                any::<bool>(),
                proptest::collection::vec(0..NAMES.len(), 0..5),
            )
                .prop_map(|(header, listed)| PlantedManifest { header, listed }),
        ),
        proptest::collection::vec(0..OUTPUTS.len(), 0..4),
        any::<bool>(),
    )
        .prop_map(|(planted, manifest, staged, adding)| Case {
            planted,
            manifest,
            staged,
            adding,
        })
}

/// What is at each name of `dir`: a file's bytes, a link's target, or a folder.
fn snapshot(dir: &Path) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return m;
    };
    for e in entries.flatten() {
        let p = e.path();
        let meta = std::fs::symlink_metadata(&p).unwrap();
        let what = if meta.file_type().is_symlink() {
            format!("link to {}", std::fs::read_link(&p).unwrap().display())
        } else if meta.is_dir() {
            "folder".into()
        } else {
            format!("file {:?}", std::fs::read(&p).unwrap())
        };
        m.insert(e.file_name().to_string_lossy().into_owned(), what);
    }
    m
}

fn work_dir() -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "hzd-ndob-outprop-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run a case and check its properties.
fn check(c: &Case) -> Result<(), TestCaseError> {
    let work = work_dir();
    let victim = work.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let dir = work.join("out");
    std::fs::create_dir(&dir).unwrap();
    for (i, what) in &c.planted {
        let p = dir.join(NAMES[*i]);
        if std::fs::symlink_metadata(&p).is_ok() {
            continue;
        }
        match what {
            Planted::File(b) => std::fs::write(&p, [*b]).unwrap(),
            Planted::Link => std::os::unix::fs::symlink(&victim, &p).unwrap(),
            Planted::Folder => {
                std::fs::create_dir(&p).unwrap();
                std::fs::write(p.join("inside"), "mine").unwrap();
            }
        }
    }
    // The names a manifest with the tool's header lists are the tool's to replace.
    let mut claimed: Vec<String> = Vec::new();
    if let Some(m) = &c.manifest {
        let p = dir.join(MANIFEST);
        if std::fs::symlink_metadata(&p).is_err() {
            let mut text = if m.header {
                "# hzd-ndob outputs: the files below were written by hzd-ndob and are replaced by its next run into this folder\n".to_string()
            } else {
                "# my notes\n".to_string()
            };
            for i in &m.listed {
                text.push_str(NAMES[*i]);
                text.push('\n');
            }
            std::fs::write(&p, text).unwrap();
            if m.header {
                claimed.extend(m.listed.iter().map(|i| NAMES[*i].to_string()));
            }
        }
    }
    let before = snapshot(&dir);
    let out = if c.adding {
        OutputDir::create_adding(&dir, Some(1))
    } else {
        OutputDir::create(&dir)
    };
    let mut staged: Vec<&str> = c.staged.iter().map(|i| OUTPUTS[*i]).collect();
    staged.sort();
    staged.dedup();
    let committed = match out {
        Err(_) => false,
        Ok(mut o) => {
            for s in &staged {
                std::fs::write(o.file(s), format!("new {s}")).unwrap();
            }
            o.commit().is_ok()
        }
    };
    let after = snapshot(&dir);
    prop_assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    // Nothing outside the claimed names and the tool's bookkeeping changed.
    let tools = |n: &str| n == MANIFEST || n == LOCK || n.starts_with(STAGING_PREFIX);
    for (name, was) in &before {
        if claimed.contains(name) || tools(name) {
            continue;
        }
        prop_assert_eq!(after.get(name), Some(was), "{} changed", name);
    }
    // No staging folder of this run stays (a planted one of a live pid 1 may).
    for name in after.keys() {
        if name.starts_with(STAGING_PREFIX) {
            prop_assert!(before.contains_key(name), "{} left behind", name);
        }
    }
    // Planted folders keep what is in them.
    for (name, was) in &before {
        if was == "folder" && !tools(name) {
            prop_assert_eq!(
                std::fs::read_to_string(dir.join(name).join("inside")).ok(),
                Some("mine".to_string())
            );
        }
    }
    if committed {
        for s in &staged {
            prop_assert_eq!(
                after.get(*s).cloned(),
                Some(format!("file {:?}", format!("new {s}").into_bytes()))
            );
        }
    }
    std::fs::remove_dir_all(&work).unwrap();
    Ok(())
}

proptest! {
    #![proptest_config(common::proptest_config(32, 300))]

    #[test]
    fn an_output_run_touches_only_the_tools_files(c in case()) {
        check(&c)?;
    }

    /// A name accepted as a folder name stays one plain entry of the folder it is joined to.
    #[test]
    fn an_accepted_name_is_one_plain_file_name(name in "\\PC{0,12}|[./\\\\a-z~]{0,8}") {
        if let Ok(n) = hzd_ndob::limits::check_name(&name) {
            let base = Path::new("/base");
            let p = base.join(n);
            prop_assert_eq!(p.parent(), Some(base));
            prop_assert_eq!(p.components().count(), 3, "{:?}", p);
            prop_assert!(!n.starts_with('.') && !n.contains('/') && !n.contains('\\'));
        }
    }
}
