//! Outputs are written as a whole (issue 17, item 11): a write that fails part-way — a full
//! disk, simulated here with a file-size limit (`ulimit -f`, SIGXFSZ ignored, so a write past
//! it fails with EFBIG as one past a full disk fails with ENOSPC) — leaves no partial file and
//! the previous run's outputs as they were; the `--out` folder is checked before the
//! simulation.

mod common;
use common::bin;
use std::path::{Path, PathBuf};

fn scenario(dir: &Path, duration: f64, rate: f64) -> PathBuf {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenarios/paper-ndob-push.toml"),
    )
    .unwrap()
    .replacen("duration = 15.0", &format!("duration = {duration:?}"), 1)
    .replacen("rate = 200.0", &format!("rate = {rate:?}"), 1)
    .replacen("plots = true", "plots = false", 1)
    .replacen("animation = \"html\"", "animation = \"none\"", 1);
    let p = dir.join(format!("s-{duration}-{rate}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// Every file of `dir` with its bytes, but the folder's lock (whose content names the last
/// writer).
fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name() != hzd_ndob::output::LOCK)
        .map(|e| {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let bytes = if e.path().is_file() {
                std::fs::read(e.path()).unwrap()
            } else {
                b"<dir>".to_vec()
            };
            (name, bytes)
        })
        .collect();
    v.sort();
    v
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hzd-ndob-outputs-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_full_disk_leaves_the_previous_outputs_and_no_partial_file() {
    let work = temp("full");
    let out = work.join("out");
    // A first run, written completely.
    let first = bin()
        .args(["run", scenario(&work, 1.0, 50.0).to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let before = listing(&out);
    assert!(before.iter().any(|(n, _)| n == "timeseries.csv"));
    // A second run whose time series (4 s at 2 kHz, ~5 MB) cannot be written past 256 KiB.
    let sc = scenario(&work, 4.0, 2000.0);
    let second = std::process::Command::new("bash")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 256; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_hzd-ndob"))
        .args(["run", sc.to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(
        err.contains("timeseries.csv") && err.contains("too large"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    // Nothing of the failed run is left, and the first run's files are untouched.
    assert_eq!(listing(&out), before);
    // Without the limit the same run replaces them.
    let third = bin()
        .args(["run", sc.to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(third.status.success());
    let after = listing(&out);
    assert_eq!(
        after.iter().map(|f| &f.0).collect::<Vec<_>>(),
        before.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    assert_ne!(after, before);
    std::fs::remove_dir_all(&work).unwrap();
}

#[test]
fn the_out_folder_is_checked_before_the_simulation() {
    let work = temp("early");
    let blocker = work.join("a-file");
    std::fs::write(&blocker, "not a folder").unwrap();
    // A run of 1e5 s would take minutes: the error must come before it.
    let sc = scenario(&work, 1e5, 0.0);
    let t0 = std::time::Instant::now();
    for (cmd, out) in [
        (vec!["run", sc.to_str().unwrap()], blocker.clone()),
        (vec!["run", sc.to_str().unwrap()], blocker.join("sub")),
        (
            vec!["simulate", "--duration", "1e5", "--rate", "0.001"],
            blocker.join("sub"),
        ),
    ] {
        let o = bin().args(&cmd).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd:?}: {err}");
        assert!(err.contains("a-file"), "{cmd:?}: {err}");
    }
    assert!(t0.elapsed().as_secs_f64() < 20.0, "{:?}", t0.elapsed());
    assert_eq!(std::fs::read_to_string(&blocker).unwrap(), "not a folder");
    // A scenario error leaves no folder behind.
    let bad = work.join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&sc)
            .unwrap()
            .replacen("eps_c = 0.1", "eps_c = -1.0", 1),
    )
    .unwrap();
    let fresh = work.join("fresh");
    let o = bin()
        .args(["run", bad.to_str().unwrap(), "--out"])
        .arg(&fresh)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!fresh.exists());
    std::fs::remove_dir_all(&work).unwrap();
}

/// `reproduce` into a folder holding other files keeps them, and leaves no staging folder.
#[test]
fn reproduce_touches_only_its_own_files() {
    let work = temp("reproduce");
    // A folder of the user's (no manifest of an earlier run) is refused, untouched.
    std::fs::write(work.join("notes.txt"), "mine").unwrap();
    let o = bin()
        .args(["reproduce", "--out"])
        .arg(&work)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("did not write") && e.contains("notes.txt"),
        "{e}"
    );
    assert_eq!(listing(&work).len(), 1);
    // Into a folder it wrote before, a file of the user's beside its outputs stays.
    std::fs::remove_file(work.join("notes.txt")).unwrap();
    let o = bin()
        .args(["reproduce", "--out"])
        .arg(&work)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(work.join("notes.txt"), "mine").unwrap();
    let o = bin()
        .args(["reproduce", "--out"])
        .arg(&work)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<String> = listing(&work).into_iter().map(|f| f.0).collect();
    assert!(names.contains(&"notes.txt".to_string()) && names.contains(&"fig5.png".into()));
    assert!(
        !names
            .iter()
            .any(|n| n.starts_with(hzd_ndob::output::STAGING_PREFIX)),
        "{names:?}"
    );
    assert_eq!(
        std::fs::read_to_string(work.join("notes.txt")).unwrap(),
        "mine"
    );
    std::fs::remove_dir_all(&work).unwrap();
}

/// `run --out DIR` never deletes a file it did not write, even at the name of an output it can
/// write (the user's `animation.gif`, `torques.png` put beside a run's outputs), and a
/// scenario's `name` cannot steer its default folder out of `out/`.
#[test]
fn run_never_removes_a_users_file_and_a_name_is_not_a_path() {
    let work = temp("users-file");
    let scenario = work.join("s.toml");
    std::fs::write(
        &scenario,
        "duration = 0.3\n[gait]\nfile = \"rabbit\"\n[output]\nanimation = \"none\"\n",
    )
    .unwrap();
    let out = work.join("out");
    let run = || {
        bin()
            .args(["run", scenario.to_str().unwrap(), "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(out.join("animation.gif"), "mine").unwrap();
    std::fs::write(out.join("animation.html"), "mine too").unwrap();
    let o = run();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(out.join("animation.gif")).unwrap(),
        "mine"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("animation.html")).unwrap(),
        "mine too"
    );
    assert!(out.join("timeseries.csv").is_file());
    for name in ["../escaped", "/tmp/abs", ".hidden", "a\\nb"] {
        std::fs::write(
            &scenario,
            format!("name = \"{name}\"\nduration = 0.3\n[gait]\nfile = \"rabbit\"\n"),
        )
        .unwrap();
        let o = bin()
            .args(["run", scenario.to_str().unwrap()])
            .current_dir(&work)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(":1:") && e.contains("name: "), "{name}: {e}");
    }
    assert!(!work.join("escaped").exists() && !work.join("out/.hidden").exists());
    std::fs::remove_dir_all(&work).unwrap();
}

/// One writer per output folder: while another writer holds it (here this test, through the
/// library), a run into it is refused with words and exit 2, and touches nothing; after, it
/// runs.
#[cfg(target_os = "linux")]
#[test]
fn a_second_writer_into_one_folder_is_refused() {
    let work = temp("second");
    let out = work.join("out");
    let sc = scenario(&work, 0.5, 50.0);
    let holder = hzd_ndob::output::OutputDir::create(&out).unwrap();
    let second = bin()
        .args(["run", sc.to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(
        err.contains("another hzd-ndob run is writing into this folder"),
        "{err}"
    );
    // The holder made the folder and wrote nothing: it goes with the holder.
    drop(holder);
    assert!(!out.exists());
    let third = bin()
        .args(["run", sc.to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(third.status.success());
    assert!(listing(&out).iter().any(|(n, _)| n == "summary.json"));
    std::fs::remove_dir_all(&work).unwrap();
}
