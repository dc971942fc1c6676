//! What writing a run's outputs costs against the run itself: `cargo bench --bench outputs`.
//! Target (issue 5): a run with all its plots ≤ 2× the run without.

use hzd_ndob::model::{AnyModel, Model};
use hzd_ndob::output::animation::{frames, push_point, write_gif, write_html};
use hzd_ndob::output::plots::write_run_figures;
use hzd_ndob::output::{write_impacts, write_timeseries};
use hzd_ndob::scenario::Scenario;

fn main() {
    divan::main();
}

fn scenario() -> (Scenario, Model<5>) {
    let path = format!(
        "{}/examples/scenarios/paper-ndob-push.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let sc = Scenario::read(&path).unwrap();
    let AnyModel::N5(m) = sc.model().clone() else {
        unreachable!()
    };
    (sc, m)
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("hzd-ndob-bench-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The paper's NDOB push run (15 s) alone.
#[divan::bench(sample_count = 20)]
fn run_only(b: divan::Bencher) {
    let (sc, m) = scenario();
    b.bench_local(|| sc.run(&m).unwrap());
}

/// The run and its data: the time series and impacts CSV (what `plots = false` writes, but
/// the small summary.json).
#[divan::bench(sample_count = 20)]
fn run_and_write_data(b: divan::Bencher) {
    let (sc, m) = scenario();
    let dir = out_dir("data");
    b.bench_local(|| {
        let run = sc.run(&m).unwrap();
        let r = &run.result;
        write_timeseries(&dir.join("timeseries.csv"), &m.joint_names, r).unwrap();
        write_impacts(&dir.join("impacts.csv"), &m.joint_names, r).unwrap();
    });
}

/// The same run and everything `hzd-ndob run` writes by default: the time series and impacts
/// CSV, the six figures (PNG + SVG) and the HTML animation.
#[divan::bench(sample_count = 20)]
fn run_and_write_all(b: divan::Bencher) {
    let (sc, m) = scenario();
    let dir = out_dir("all");
    b.bench_local(|| {
        let run = sc.run(&m).unwrap();
        let r = &run.result;
        write_timeseries(&dir.join("timeseries.csv"), &m.joint_names, r).unwrap();
        write_impacts(&dir.join("impacts.csv"), &m.joint_names, r).unwrap();
        write_run_figures(&dir, &m.joint_names, r, run.push_window).unwrap();
        let f = frames(&m, r, push_point(&run.built.cfg, &m), true, 20.0, "bench");
        write_html(&dir.join("animation.html"), &f).unwrap();
    });
}

/// The animated GIF alone (opt-in: `animation = "gif"`).
#[divan::bench(sample_count = 5)]
fn write_gif_15s(b: divan::Bencher) {
    let (sc, m) = scenario();
    let run = sc.run(&m).unwrap();
    let f = frames(
        &m,
        &run.result,
        push_point(&run.built.cfg, &m),
        true,
        20.0,
        "bench",
    );
    let dir = out_dir("gif");
    b.bench_local(|| write_gif(&dir.join("a.gif"), &f, (720, 360)).unwrap());
}

/// Ten small outputs staged and committed into a folder that holds the previous run's ten and
/// a file of yours: with `undo_log`, a folder of yours inside too, which cannot be hard-linked,
/// so the commit falls back from the exchange of folders to the undo log.
fn commit_ten(b: divan::Bencher, undo_log: bool) {
    let dir = out_dir(if undo_log {
        "commit-undo"
    } else {
        "commit-exchange"
    });
    let stage = || {
        let o = hzd_ndob::output::OutputDir::create(&dir).unwrap();
        for i in 0..10 {
            std::fs::write(o.file(&format!("f{i}.csv")), "1,2,3\n").unwrap();
        }
        o
    };
    stage().commit().unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    if undo_log {
        std::fs::create_dir_all(dir.join("mine")).unwrap();
    }
    b.bench_local(|| stage().commit().unwrap());
}

/// An output folder's commit by one exchange of folders (`OutputDir::commit`; Linux).
#[divan::bench(sample_count = 50)]
fn commit_ten_files_exchange(b: divan::Bencher) {
    commit_ten(b, false);
}

/// The same by the undo log (the fallback).
#[divan::bench(sample_count = 50)]
fn commit_ten_files_undo_log(b: divan::Bencher) {
    commit_ten(b, true);
}
