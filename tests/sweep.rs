//! Sweeps: determinism (threads), shards and their merge, sampling, and checked input.

mod common;
use hzd_ndob::sweep::{merge, Shard, Sweep, SweepError, SweepTable};

fn scenario_path() -> String {
    format!(
        "{}/examples/scenarios/paper-nominal-push.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// A small sweep: two controllers × three push magnitudes, 3.5 s runs.
fn small(extra: &str) -> String {
    format!(
        r#"name = "small"
scenario = "{}"
{extra}

[[axis]]
key = "duration"
values = [3.5]

[[axis]]
key = "observer.kind"
values = ["none", "hybrid"]

[[axis]]
name = "push_N"
key = "disturbance[0].profile.magnitude"
from = -5.0
to = -45.0
n = 3

[[axis]]
name = "hold_s"
values = [0.5]
set = [{{ key = "disturbance[0].profile.hold_end", offset = 3.0 }}, {{ key = "disturbance[0].profile.end", offset = 4.0 }}]
"#,
        scenario_path()
    )
}

fn parse(text: &str) -> Result<Sweep, SweepError> {
    Sweep::parse(text, "sweeps/small.toml")
}

fn col(t: &SweepTable, name: &str) -> usize {
    t.columns.iter().position(|c| c == name).unwrap()
}

#[test]
fn a_sweep_is_the_same_on_one_thread_or_two_and_in_shards() {
    let sw = parse(&small("")).unwrap();
    assert_eq!(sw.len(), 6);
    let one = sw.run(Shard::ALL, Some(1), &|| {}).unwrap();
    let two = sw.run(Shard::ALL, Some(2), &|| {}).unwrap();
    assert_eq!(one, two, "the table does not depend on the thread count");
    assert_eq!(one.rows.len(), 6);
    // The runs really ran, and really differ: the -45 N push stops the nominal controller.
    let (fell, push, kind) = (
        col(&one, "fell"),
        col(&one, "push_N"),
        col(&one, "observer_kind"),
    );
    for r in &one.rows {
        assert!(r[fell] == "true" || r[fell] == "false", "{r:?}");
        assert!(r.last().unwrap().is_empty(), "no errors: {r:?}");
    }
    let nominal_hard = one
        .rows
        .iter()
        .find(|r| r[kind] == "none" && r[push] == "-45.0")
        .unwrap();
    assert_eq!(nominal_hard[fell], "true", "{nominal_hard:?}");
    let easy = one
        .rows
        .iter()
        .find(|r| r[kind] == "hybrid" && r[push] == "-5.0")
        .unwrap();
    assert_eq!(easy[fell], "false", "{easy:?}");
    // Three shards, merged (in any order), are the whole sweep.
    let parts: Vec<_> = [3, 1, 2]
        .into_iter()
        .map(|i| {
            let s = Shard { index: i, count: 3 };
            let t = sw.run(s, Some(1), &|| {}).unwrap();
            (sw.shard_info(s, &t), t)
        })
        .collect();
    assert_eq!(merge(&sw, &parts).unwrap(), one);
    // A missing, a repeated, or a foreign shard is refused.
    let e = merge(&sw, &parts[..2]).unwrap_err().to_string();
    assert!(e.contains("missing"), "{e}");
    let mut dup = parts.clone();
    dup.push(parts[0].clone());
    let e = merge(&sw, &dup).unwrap_err().to_string();
    assert!(e.contains("twice"), "{e}");
    let other = parse(&small("description = \"changed\"")).unwrap();
    let e = merge(&other, &parts).unwrap_err().to_string();
    assert!(e.contains("different sweep"), "{e}");
    // A shard whose rows were edited after it was written (a fall turned into a walk), or whose
    // run index is written differently ("+0", "01"), is refused (issue 17, item 3).
    let fell_col = one.columns.iter().position(|c| c == "fell").unwrap();
    let mut edited = parts.clone();
    let row = edited[0]
        .1
        .rows
        .iter_mut()
        .find(|r| r[fell_col] == "true")
        .expect("a run that falls");
    row[fell_col] = "false".into();
    let e = merge(&sw, &edited).unwrap_err().to_string();
    assert!(e.contains("not the ones it was written with"), "{e}");
    for index in ["+0", "01"] {
        let mut renamed = parts.clone();
        let k = renamed
            .iter()
            .position(|(_, t)| t.rows[0][0] == "0")
            .unwrap();
        renamed[k].1.rows[0][0] = index.into();
        renamed[k].0.rows_hash = {
            let t = &renamed[k].1;
            sw.shard_info(Shard { index: 1, count: 3 }, t).rows_hash
        };
        let e = merge(&sw, &renamed).unwrap_err().to_string();
        assert!(e.contains("no valid run index"), "{index}: {e}");
    }
    // The table survives a CSV round trip (fall reasons contain commas).
    let path = std::env::temp_dir().join(format!("hzd-ndob-sweep-{}.csv", std::process::id()));
    one.write_csv(&path).unwrap();
    assert_eq!(SweepTable::read_csv(&path).unwrap(), one);
    std::fs::remove_file(&path).ok();
}

#[test]
fn random_samples_are_seeded_in_range_and_shared_by_the_controllers() {
    let text = |seed: u64| {
        small(&format!("[sample]\nn = 4\nseed = {seed}\n"))
            .replace("n = 3\n", "")
            .replace("from = -5.0", "from = -2.0")
            .replace("to = -45.0", "to = -8.0")
    };
    let a = parse(&text(1)).unwrap();
    let b = parse(&text(1)).unwrap();
    let c = parse(&text(2)).unwrap();
    assert_eq!(a.len(), 2 * 4);
    let draws = |s: &Sweep| -> Vec<f64> {
        (0..s.len())
            .map(|i| s.values(i)[2].as_float().unwrap())
            .collect()
    };
    let (da, db, dc) = (draws(&a), draws(&b), draws(&c));
    assert_eq!(da, db);
    assert_ne!(da, dc);
    assert!(da.iter().all(|&x| (-8.0..=-2.0).contains(&x)), "{da:?}");
    // The nominal and the NDOB runs meet the same four pushes.
    assert_eq!(da[..4], da[4..]);
    let distinct = da[..4].windows(2).all(|w| w[0] != w[1]);
    assert!(distinct, "{da:?}");
    // The same seed gives the same table on one thread or two.
    let t1 = a.run(Shard::ALL, Some(1), &|| {}).unwrap();
    let t2 = b.run(Shard::ALL, Some(2), &|| {}).unwrap();
    assert_eq!(t1, t2);
    assert_ne!(t1, c.run(Shard::ALL, Some(2), &|| {}).unwrap());
}

fn error_of(text: &str) -> (usize, String, String) {
    match parse(text) {
        Err(SweepError::At {
            line, key, message, ..
        }) => (line, key, message),
        other => panic!("expected a located error, got {other:?}"),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn sweep_mistakes_name_the_line_the_key_and_what_is_wrong() {
    let base = small("");
    for (from, to, needle, key, says) in [
        (
            "key = \"observer.kind\"",
            "key = \"observer.knd\"",
            "observer.knd",
            "axis[1].key",
            "unknown field `knd`",
        ),
        (
            "values = [\"none\", \"hybrid\"]",
            "values = [\"none\", \"hybird\"]",
            "observer.kind",
            "axis[1].key",
            "hybird",
        ),
        ("n = 3", "n = 0", "n = 0", "axis[2].n", "n"),
        (
            "key = \"disturbance[0].profile.magnitude\"",
            "key = \"disturbance[3].profile.magnitude\"",
            "disturbance[3]",
            "axis[2].key",
            "has 1 entries",
        ),
        (
            "[[axis]]\nkey = \"duration\"",
            "[[axis]]\nkee = \"duration\"",
            "kee = ",
            "axis[0].kee",
            "unknown field",
        ),
    ] {
        let t = base.replacen(from, to, 1);
        assert_ne!(t, base, "{from}");
        let (line, k, msg) = error_of(&t);
        assert_eq!(k, key, "{to}: {msg}");
        assert_eq!(line, line_of(&t, needle), "{to}: {k}: {msg}");
        assert!(msg.contains(says), "{to}: {msg}");
    }
    // A name used twice: at the second.
    let t = base.replace("name = \"hold_s\"", "name = \"push_N\"");
    let (line, k, msg) = error_of(&t);
    let lines: Vec<&str> = t.lines().collect();
    let last = lines
        .iter()
        .rposition(|l| l.contains("name = \"push_N\""))
        .unwrap()
        + 1;
    assert_eq!((k.as_str(), line), ("axis[3].name", last));
    assert!(msg.contains("used twice"), "{msg}");
    // Both a list and a range: the error is at the axis's table.
    let t = base.replace("values = [0.5]", "values = [0.5]\nfrom = 1.0\nto = 2.0");
    let (line, k, msg) = error_of(&t);
    assert_eq!(
        (k.as_str(), line),
        ("axis[3]", line_of(&t, "name = \"hold_s\"") - 1)
    );
    assert!(msg.contains("give `values"), "{msg}");
    let t = small("[heatmap]\nx = \"hold_s\"\ny = \"push\"\n");
    let (line, k, msg) = error_of(&t);
    assert_eq!(
        (k.as_str(), line),
        ("heatmap.y", line_of(&t, "y = \"push\""))
    );
    assert!(
        msg.contains("axes are: duration, observer_kind, push_N, hold_s"),
        "{msg}"
    );
    // A list of names is a grid's category axis; with [sample] it can only be the facet.
    let t = small("[heatmap]\nx = \"observer.kind\"\ny = \"push_N\"\n");
    assert!(parse(&t).is_ok());
    let t = small("[sample]\nn = 4\nseed = 1\n[heatmap]\nx = \"observer.kind\"\ny = \"push_N\"\n")
        .replace("n = 3\n", "");
    assert!(error_of(&t).2.contains("non-numeric"), "{:?}", error_of(&t));
    // The base scenario's own mistakes keep their file and line.
    let e = Sweep::parse(
        &small("").replace("paper-nominal-push", "no-such"),
        "s.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("scenario") && e.contains("no-such"), "{e}");
}

#[test]
fn the_command_writes_the_table_and_map_and_nothing_when_invalid() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-sweep-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("small.toml");
    std::fs::write(
        &file,
        small("[heatmap]\nx = \"hold_s\"\ny = \"push_N\"\nfacet = \"observer.kind\"\n"),
    )
    .unwrap();
    let out = dir.join("out");
    let o = common::run(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("6 runs"), "{stdout}");
    for f in ["runs.csv", "sweep.json", "survival.png", "survival.svg"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The units beside the table, column for column (issue 19).
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let units: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("runs.units.json")).unwrap())
            .unwrap();
    assert_eq!(units.keys().map(String::as_str).collect::<Vec<_>>(), header);
    assert_eq!(units["push_N"], "N");
    assert_eq!(units["hold_s"], "s");
    assert_eq!(units["rms_output_norm"], "rad");
    assert_eq!(units["observer_kind"], "");
    // Shards through the command line, merged.
    let sharded = dir.join("sharded");
    let mut csvs = Vec::new();
    for i in 1..=2 {
        let s = format!("{i}/2");
        let o = common::run(&[
            "sweep",
            file.to_str().unwrap(),
            "--out",
            sharded.to_str().unwrap(),
            "--shard",
            &s,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        csvs.push(sharded.join(format!("runs.shard-{i}-of-2.csv")));
    }
    let merged = dir.join("merged");
    let mut args = vec!["merge-shards", file.to_str().unwrap()];
    args.extend(csvs.iter().map(|p| p.to_str().unwrap()));
    args.extend(["--out", merged.to_str().unwrap()]);
    let o = common::run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(merged.join("runs.csv")).unwrap(),
        std::fs::read(out.join("runs.csv")).unwrap()
    );
    // An invalid sweep: one line, exit code 2, nothing written.
    std::fs::write(
        &file,
        small("").replace("observer.kind\"", "observer.knd\""),
    )
    .unwrap();
    let bad = dir.join("bad");
    let o = common::run(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("axis[1].key") && err.contains("knd"), "{err}");
    assert!(!bad.exists());
    let o = common::run(&["sweep", "x.toml", "--shard", "3/2"]);
    assert_eq!(o.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_example_sweep_checks_and_runs_a_slice() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/sweeps");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let sw = Sweep::read(p.to_str().unwrap()).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            sw.file.heatmap.is_some(),
            "{}: the examples draw a map",
            p.display()
        );
        // A slice from the middle (both controllers' runs lie elsewhere; these must run clean).
        let t = sw
            .run(
                Shard {
                    index: 20,
                    count: 40,
                },
                None,
                &|| {},
            )
            .unwrap();
        assert!(!t.rows.is_empty());
        let err = col(&t, "error");
        for r in &t.rows {
            assert!(r[err].is_empty(), "{}: {:?}", p.display(), r);
        }
        n += 1;
    }
    assert!(n >= 2);
}

/// A sweep over a field that takes whole numbers (the step a push starts in): a range gives
/// whole numbers, on a grid or drawn at random, and a grid that steps by fractions is refused.
#[test]
fn integer_fields_take_ranges() {
    let sweep = |axis: &str, extra: &str| {
        format!(
            r#"name = "steps"
scenario = "{}"
{extra}

[[axis]]
key = "duration"
values = [3.0]

[[axis]]
key = "disturbance[0].onset.phase"
values = [0.5]

[[axis]]
name = "shape"
values = [0.0]
set = [{{ key = "disturbance[0].profile.start", offset = 0.0 }}, {{ key = "disturbance[0].profile.full", offset = 0.1 }}, {{ key = "disturbance[0].profile.hold_end", offset = 0.2 }}, {{ key = "disturbance[0].profile.end", offset = 0.3 }}]

[[axis]]
key = "disturbance[0].onset.step"
{axis}
"#,
            scenario_path()
        )
    };
    let grid = parse(&sweep("from = 2\nto = 4\nn = 3", "")).unwrap();
    let steps: Vec<i64> = (0..grid.len())
        .map(|i| grid.values(i)[3].as_integer().unwrap())
        .collect();
    assert_eq!(steps, [2, 3, 4]);
    let t = grid.run(Shard::ALL, Some(2), &|| {}).unwrap();
    let step = col(&t, "disturbance_0_onset_step");
    let cells: Vec<&str> = t.rows.iter().map(|r| r[step].as_str()).collect();
    assert_eq!(cells, ["2", "3", "4"]);
    for r in &t.rows {
        assert!(r.last().unwrap().is_empty(), "no errors: {r:?}");
    }
    // 2, 2.67, 3.33, 4: refused at the axis, before anything runs.
    let text = sweep("from = 2\nto = 4\nn = 4", "");
    let (line, key, msg) = error_of(&text);
    assert_eq!(key, "axis[3].n");
    assert_eq!(line, line_of(&text, "n = 4"));
    assert!(msg.contains("whole numbers"), "{msg}");
    // Random draws are whole numbers from the range, all of them in 25 draws.
    let drawn = parse(&sweep("from = 2\nto = 5", "[sample]\nn = 25\nseed = 3\n")).unwrap();
    let mut seen: Vec<i64> = (0..drawn.len())
        .map(|i| drawn.values(i)[3].as_integer().unwrap())
        .collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen, [2, 3, 4, 5]);
    let text = sweep("from = 2.2\nto = 2.8", "[sample]\nn = 5\nseed = 3\n");
    let (_, key, msg) = error_of(&text);
    assert_eq!(key, "axis[3].from");
    assert!(msg.contains("there is none"), "{msg}");
}

/// The fingerprint that ties shards to their sweep covers the gait file and the model, not just
/// the sweep and scenario text (issue 17, item 3): the same files with another gait file are
/// another sweep.
#[test]
fn the_fingerprint_covers_the_gait_and_the_model() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-fp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gait = hzd_ndob::gait::builtin::gait_text("rabbit").unwrap();
    let scenario = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/scenarios/paper-ndob-push.toml"
    ))
    .unwrap()
    .replace("file = \"rabbit\"", "file = \"gait.toml\"");
    std::fs::write(dir.join("s.toml"), scenario).unwrap();
    let sweep = "name = \"fp\"\nscenario = \"s.toml\"\n[[axis]]\nkey = \"observer.kind\"\nvalues = [\"hybrid\"]\n";
    std::fs::write(dir.join("w.toml"), sweep).unwrap();
    let fp = |g: &str| {
        std::fs::write(dir.join("gait.toml"), g).unwrap();
        Sweep::read(dir.join("w.toml").to_str().unwrap())
            .unwrap()
            .fingerprint()
    };
    let a = fp(gait);
    assert_eq!(a, fp(gait));
    let b = fp(&format!("{gait}note = \"a copy\"\n"));
    assert_ne!(a, b, "a changed gait file changes the fingerprint");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `examples/slurm/`: `submit.sh` with a stand-in `sbatch` that runs the array tasks one after
/// the other (with SLURM's variables) and then the dependent merge gives the unsharded table.
#[test]
fn the_slurm_example_gives_the_unsharded_table() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("bin")).unwrap();
    let file = dir.join("small.toml");
    std::fs::write(&file, small("")).unwrap();
    // The stand-in: `--array=1-N script args` runs the script N times as tasks 1..N and prints
    // a job id; `--dependency=afterok:ID script args` runs it once, after them.
    let sbatch = dir.join("bin/sbatch");
    std::fs::write(
        &sbatch,
        r#"#!/usr/bin/env bash
set -euo pipefail
array=""
while [[ "$1" == --* ]]; do
  case "$1" in --array=*) array=${1#--array=} ;; esac
  shift
done
script=$1; shift
if [ -n "$array" ]; then
  n=${array#1-}
  for i in $(seq 1 "$n"); do
    SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_TASK_COUNT=$n SLURM_CPUS_PER_TASK=1 bash "$script" "$@" >&2
  done
else
  bash "$script" "$@" >&2
fi
echo 4242
"#,
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&sbatch, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = dir.join("out");
    let path = format!(
        "{}:{}",
        dir.join("bin").display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = std::process::Command::new("bash")
        .arg("examples/slurm/submit.sh")
        .args([file.to_str().unwrap(), out.to_str().unwrap(), "3"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("PATH", path)
        .env("HZD_NDOB", env!("CARGO_BIN_EXE_hzd-ndob"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for i in 1..=3 {
        assert!(out.join(format!("runs.shard-{i}-of-3.csv")).exists());
    }
    let whole = dir.join("whole");
    let o = common::run(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        whole.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("runs.csv")).unwrap(),
        std::fs::read(whole.join("runs.csv")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--resume` (issue 17): a sweep killed part-way goes on from the rows its journal holds and
/// ends with the table of an uninterrupted sweep, byte for byte; a journal line cut short or
/// edited is dropped and its run run again; a journal of another sweep is refused.
#[test]
fn an_interrupted_sweep_resumes_to_the_same_table() {
    let work = std::env::temp_dir().join(format!("hzd-ndob-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    // 48 runs of 6 s on one thread: long enough to be killed part-way.
    let text = small("")
        .replace("values = [3.5]", "values = [6.0]")
        .replace("n = 3", "n = 24");
    let file = work.join("sweep.toml");
    std::fs::write(&file, &text).unwrap();
    let file = file.to_str().unwrap();
    let sweep = |out: &std::path::Path, extra: &[&str]| {
        let mut c = common::bin();
        c.args(["sweep", file, "--threads", "1", "--out"])
            .arg(out)
            .args(extra);
        c
    };
    let full = work.join("full");
    assert!(sweep(&full, &[]).output().unwrap().status.success());
    let expected = std::fs::read(full.join("runs.csv")).unwrap();
    assert!(
        !full.join("runs.partial.csv").exists(),
        "a finished sweep leaves no journal"
    );

    // Kill a sweep once its journal holds 10 rows.
    let out = work.join("cut");
    let journal = out.join("runs.partial.csv");
    let mut child = sweep(&out, &[]).spawn().unwrap();
    let t0 = std::time::Instant::now();
    loop {
        let rows =
            std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count().saturating_sub(1));
        if rows >= 10 || t0.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.join("runs.csv").exists(), "killed before the end");
    let kept = std::fs::read_to_string(&journal).unwrap();
    let done = kept.lines().count() - 1;
    assert!((10..48).contains(&done), "{done} rows when killed");
    // Cut the last row short and edit another's numbers: both are run again.
    let mut lines: Vec<String> = kept.lines().map(String::from).collect();
    let last = lines.pop().unwrap();
    lines[2] = lines[2].replace(",false,", ",true,");
    // (Cut at a byte, as a kill can: possibly inside a character.)
    let damaged = [
        lines.join("\n").as_bytes(),
        b"\n",
        &last.as_bytes()[..last.len() / 2],
    ]
    .concat();
    std::fs::write(&journal, damaged).unwrap();

    let o = sweep(&out, &["--resume"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let edited_dropped = usize::from(kept.lines().nth(2) != Some(lines[2].as_str()));
    assert!(
        err.contains(&format!(
            "resuming: {} of 48 runs",
            done - 1 - edited_dropped
        )),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join("runs.csv")).unwrap(), expected);
    assert!(!journal.exists());

    // A journal from another sweep is refused, and nothing is run.
    std::fs::write(&journal, "# hzd-ndob sweep journal 1: sweep other\n").unwrap();
    let o = sweep(&out, &["--resume"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("runs.partial.csv") && err.contains("not the one asked for"),
        "{err}"
    );
    // An empty one says so (it was "not the one asked for" before).
    std::fs::write(&journal, "").unwrap();
    let o = sweep(&out, &["--resume"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("runs.partial.csv: is empty") && err.contains("without --resume"),
        "{err}"
    );
    std::fs::remove_dir_all(&work).unwrap();
}

/// Issue 19: sweep columns are names MATLAB and pandas take (a key's dots and brackets become
/// `_`; a name that is not one is refused with one that is), the heatmap still takes the key,
/// and the figure labels are readable.
#[test]
fn columns_are_identifiers_and_labels_are_readable() {
    use hzd_ndob::sweep::{column_name, readable};
    assert_eq!(column_name("observer.kind"), "observer_kind");
    assert_eq!(
        column_name("disturbance[0].profile.magnitude"),
        "disturbance_0_profile_magnitude"
    );
    assert_eq!(column_name("2x"), "x2x");
    assert_eq!(readable("push_N"), "push (N)");
    assert_eq!(readable("hold_s"), "hold (s)");
    assert_eq!(readable("observer_kind"), "observer kind");
    let sw = parse(&small(
        "[heatmap]\nx = \"hold_s\"\ny = \"push_N\"\nfacet = \"observer.kind\"\n",
    ))
    .unwrap();
    for c in sw.columns() {
        assert!(
            c.chars().next().unwrap().is_ascii_alphabetic()
                && c.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_'),
            "{c}"
        );
    }
    let t = sw.run(Shard::ALL, Some(2), &|| {}).unwrap();
    let panels = sw.survival_panels(&t).unwrap();
    assert_eq!(panels.len(), 2);
    assert_eq!(
        (panels[0].x_label.as_str(), panels[0].y_label.as_str()),
        ("hold (s)", "push (N)")
    );
    assert!(
        panels[0].title.starts_with("observer kind: none ("),
        "{}",
        panels[0].title
    );
    // A given label is used; a name that is not an identifier is refused with a suggestion.
    let labelled = small("").replacen(
        "name = \"push_N\"",
        "name = \"push_N\"\nlabel = \"backward push (N)\"",
        1,
    );
    let sw = parse(&format!(
        "{labelled}\n[heatmap]\nx = \"hold_s\"\ny = \"push_N\"\n"
    ))
    .unwrap();
    let panels = sw
        .survival_panels(&sw.run(Shard::ALL, Some(2), &|| {}).unwrap())
        .unwrap();
    assert_eq!(panels[0].y_label, "backward push (N)");
    let bad = small("").replacen("name = \"push_N\"", "name = \"push N\"", 1);
    let msg = parse(&bad).unwrap_err().to_string();
    assert!(
        msg.contains("'push N' is not a column name") && msg.contains("'push_N'"),
        "{msg}"
    );
}

/// `--shard` with huge numbers is refused or splits without overflow.
#[test]
fn shards_of_any_size_do_not_overflow() {
    use hzd_ndob::sweep::Shard;
    for s in [
        "18446744073709551615/18446744073709551615",
        "1/1000001",
        "0/3",
        "4/3",
    ] {
        assert!(Shard::parse(s).is_err(), "{s}");
    }
    let last = Shard::parse("1000000/1000000").unwrap();
    let r = last.range(usize::MAX);
    assert_eq!(r.end, usize::MAX);
    assert!(r.start < r.end);
    let mut end = 0;
    for i in 1..=7 {
        let r = Shard::parse(&format!("{i}/7")).unwrap().range(100);
        assert_eq!(r.start, end);
        end = r.end;
    }
    assert_eq!(end, 100);
}

/// A sweep reads its scenario's gait file once: replacing the file after the sweep was read
/// (as a user editing it mid-sweep would) changes none of its rows.
#[test]
fn a_sweep_runs_the_gait_it_read_whatever_happens_to_the_file() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-sweep-gait-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gait = dir.join("gait.toml");
    let shipped = format!("{}/models/gaits/rabbit.toml", env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(&shipped, &gait).unwrap();
    let base = std::fs::read_to_string(scenario_path()).unwrap().replacen(
        "file = \"rabbit\"",
        "file = \"gait.toml\"",
        1,
    );
    assert!(base.contains("gait.toml"));
    std::fs::write(dir.join("s.toml"), base).unwrap();
    let text = "scenario = \"s.toml\"\n[[axis]]\nkey = \"duration\"\nvalues = [1.0, 1.5]\n";
    let path = dir.join("sw.toml");
    let sw = Sweep::parse(text, path.to_str().unwrap()).unwrap();
    let before = sw.run(Shard::ALL, Some(1), &|| {}).unwrap();
    std::fs::write(&gait, "not a gait any more").unwrap();
    let after = sw.run(Shard::ALL, Some(1), &|| {}).unwrap();
    assert_eq!(before.rows, after.rows);
    assert!(Sweep::parse(text, path.to_str().unwrap()).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A sweep of more than `MAX_RUNS` runs is refused before its plan is made, at the axis that
/// asks too much or at the product (a grid of 1e8 values aborted on its allocation before).
#[test]
fn a_sweep_beyond_the_runs_limit_is_refused_before_its_plan() {
    use hzd_ndob::sweep::MAX_RUNS;
    let big = small("").replacen("n = 3", &format!("n = {}", MAX_RUNS * 100), 1);
    let (_, key, msg) = error_of(&big);
    assert_eq!(key, "axis[2].n", "{msg}");
    assert!(msg.contains("too many"), "{msg}");
    // Axes each within the limit whose product is not: 2 × (MAX_RUNS / 2 + 1) runs. (Not
    // through `error_of`: an accepted sweep of a million runs prints a million values.)
    let product = small("").replacen("n = 3", &format!("n = {}", MAX_RUNS / 2 + 1), 1);
    match parse(&product) {
        Err(SweepError::At { key, message, .. }) => {
            assert_eq!(key, "axis", "{message}");
            assert!(
                message.contains(&format!("more than {MAX_RUNS} runs")),
                "{message}"
            );
        }
        Err(e) => panic!("{e}"),
        Ok(sw) => panic!("accepted with {} runs", sw.len()),
    }
    let draws = small("[sample]\nn = 2000000\nseed = 1\n");
    let (_, key, msg) = error_of(&draws);
    assert_eq!(key, "sample.n", "{msg}");
}

/// A survival map over a category axis (the observer's kind on y) and one without y (one row
/// over the push, a panel per observer): each cell the fraction of its runs that walk, the
/// categories named in their axis' order.
#[test]
fn a_survival_map_takes_a_category_axis_or_one_row() {
    let two = parse(&small("[heatmap]\nx = \"push_N\"\ny = \"observer.kind\"\n")).unwrap();
    let t = two.run(Shard { index: 1, count: 1 }, None, &|| {}).unwrap();
    assert_eq!(t.rows.len(), 6);
    let panels = two.survival_panels(&t).unwrap();
    assert_eq!(panels.len(), 1);
    let p = &panels[0];
    assert_eq!(p.y_names, ["none", "hybrid"]);
    assert!(p.x_names.is_empty());
    assert_eq!(p.cells.len(), 6);
    let col = |n: &str| t.columns.iter().position(|c| c == n).unwrap();
    for r in &t.rows {
        let y = p
            .y_names
            .iter()
            .position(|n| *n == r[col("observer_kind")])
            .unwrap() as f64;
        let x: f64 = r[col("push_N")].parse().unwrap();
        let cell = p.cells.iter().find(|c| c.0 == x && c.1 == y).unwrap();
        assert_eq!(cell.2, if r[col("fell")] == "false" { 1.0 } else { 0.0 });
    }
    let one = parse(&small(
        "[heatmap]\nx = \"push_N\"\nfacet = \"observer.kind\"\n",
    ))
    .unwrap();
    let panels = one.survival_panels(&t).unwrap();
    assert_eq!(panels.len(), 2);
    for p in &panels {
        assert_eq!(p.y_names, [""]);
        assert_eq!(p.cells.len(), 3);
        assert!(p.cells.iter().all(|c| c.1 == 0.0));
    }
    let dir = std::env::temp_dir().join(format!("hzd-ndob-sweep-cat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    hzd_ndob::output::plots::write_survival_map(&dir.join("survival"), &panels).unwrap();
    let svg = std::fs::read_to_string(dir.join("survival.svg")).unwrap();
    assert!(svg.contains("observer kind: hybrid") && svg.contains("push (N)"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The momentum, extended-state and Kalman observers are values of the `observer.kind` axis like
/// the NDOB, and the setting all have (`observer.eps`) an axis over all.
#[test]
fn a_sweep_runs_the_momentum_and_extended_state_observers_beside_the_ndob() {
    let text = small("").replace(
        "values = [\"none\", \"hybrid\"]",
        "values = [\"hybrid\", \"momentum\", \"eso\", \"kalman\"]\n\n[[axis]]\nkey = \"observer.eps\"\nvalues = [0.05, 0.1]",
    );
    let sw = parse(&text).unwrap();
    assert_eq!(sw.len(), 24);
    let t = sw.run(Shard::ALL, None, &|| {}).unwrap();
    let (kind, push, fell) = (col(&t, "observer_kind"), col(&t, "push_N"), col(&t, "fell"));
    let momentum: Vec<_> = t.rows.iter().filter(|r| r[kind] == "momentum").collect();
    assert_eq!(momentum.len(), 6);
    for r in &t.rows {
        assert!(r.last().unwrap().is_empty(), "no errors: {r:?}");
    }
    for r in momentum.iter().filter(|r| r[push] == "-5.0") {
        assert_eq!(r[fell], "false", "{r:?}");
    }
    for observer in ["eso", "kalman"] {
        let rows: Vec<_> = t.rows.iter().filter(|r| r[kind] == observer).collect();
        assert_eq!(rows.len(), 6);
        for r in rows.iter().filter(|r| r[push] == "-5.0") {
            assert_eq!(r[fell], "false", "{observer}: {r:?}");
        }
    }
}

/// The extended Kalman filter, which runs on a controller clock only, is a value of the
/// `observer.kind` axis with a clock set by an axis of one value; without one, the sweep is
/// refused where it is read, at the axis, with the reason.
#[test]
fn a_sweep_runs_the_extended_kalman_filter_on_a_clock_and_says_why_not_without_one() {
    let kinds = small("").replace(
        "values = [\"none\", \"hybrid\"]",
        "values = [\"hybrid\", \"ekf\"]",
    );
    let clocked = kinds.replace(
        "[[axis]]\nkey = \"duration\"",
        "[[axis]]\nkey = \"controller.rate\"\nvalues = [1000.0]\n\n[[axis]]\nkey = \"duration\"",
    );
    let t = parse(&clocked)
        .unwrap()
        .run(Shard::ALL, None, &|| {})
        .unwrap();
    let (kind, push, fell) = (col(&t, "observer_kind"), col(&t, "push_N"), col(&t, "fell"));
    assert_eq!(t.rows.len(), 6);
    for r in &t.rows {
        assert!(r.last().unwrap().is_empty(), "no errors: {r:?}");
    }
    let ekf: Vec<_> = t.rows.iter().filter(|r| r[kind] == "ekf").collect();
    assert_eq!(ekf.len(), 3);
    for r in ekf.iter().filter(|r| r[push] == "-5.0") {
        assert_eq!(r[fell], "false", "{r:?}");
    }
    let e = parse(&kinds).unwrap_err().to_string();
    assert!(
        e.contains("axis[1].key")
            && e.contains("observer_kind = ekf")
            && e.contains("controller clock only"),
        "{e}"
    );
}
