//! Sweep throughput: `cargo bench --bench sweep`. The target (issue 5) is a 1,000-run sweep of
//! 15 s push scenarios in ≤ 20 s on a 2-core machine; the run is the paper's push with its
//! magnitude and hold time varied, for the nominal controller and the hybrid NDOB.

use hzd_ndob::sweep::{Shard, Sweep};

fn main() {
    divan::main();
}

fn sweep(runs_per_controller: (usize, usize)) -> Sweep {
    let scenario = format!(
        "{}/examples/scenarios/paper-nominal-push.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let (n_push, n_hold) = runs_per_controller;
    let text = format!(
        r#"scenario = "{scenario}"
[[axis]]
key = "observer.kind"
values = ["none", "hybrid"]
[[axis]]
key = "disturbance[0].profile.magnitude"
from = -1.0
to = -20.0
n = {n_push}
[[axis]]
name = "hold_s"
from = 0.0
to = 4.5
n = {n_hold}
set = [{{ key = "disturbance[0].profile.hold_end", offset = 3.0 }}, {{ key = "disturbance[0].profile.end", offset = 4.0 }}]
"#
    );
    Sweep::parse(&text, "benches/sweep.toml").unwrap()
}

/// 2 controllers × 25 magnitudes × 20 hold times = 1,000 runs of 15 s, on all cores.
#[divan::bench(sample_count = 1, sample_size = 1)]
fn sweep_1000_push_runs(b: divan::Bencher) {
    let sw = sweep((25, 20));
    assert_eq!(sw.len(), 1000);
    b.bench_local(|| sw.run(Shard::ALL, None, &|| {}).unwrap());
}

/// The same runs on one thread (the parallel speed-up is the ratio of the two).
#[divan::bench(sample_count = 1, sample_size = 1)]
fn sweep_100_push_runs_one_thread(b: divan::Bencher) {
    let sw = sweep((5, 10));
    b.bench_local(|| sw.run(Shard::ALL, Some(1), &|| {}).unwrap());
}
