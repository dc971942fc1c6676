"""Speed of the Python package against the CLI: `python python/bench/bench.py` (after
`pip install ./python` and `cargo build --release`). Prints medians; docs/performance.md holds
the figures measured with it."""

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import hzd_ndob as hz

ROOT = Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "hzd-ndob"


def median_time(f, n, repeat=7):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            f()
        times.append((time.perf_counter() - t0) / n)
    return statistics.median(times)


def main():
    m = hz.Model("rabbit")
    q = np.array([0.2, 0.3, -0.4, -0.3, 0.4])
    qd = np.array([-0.8, 0.5, 0.4, 1.0, -1.5])
    u = np.array([1.0, 2.0, 3.0, 4.0])
    print(f"forward_dynamics: {median_time(lambda: m.forward_dynamics(q, qd, u), 20000) * 1e6:.2f} µs per call")
    raw = m._m
    print(f"  (the extension alone, arrays checked in Rust: {median_time(lambda: raw.forward_dynamics(q, qd, u), 20000) * 1e6:.2f} µs)")
    n = 10000
    rng = np.random.default_rng(0)
    Q, QD, U = rng.normal(0, 0.3, (n, 5)), rng.normal(0, 1, (n, 5)), rng.normal(0, 5, (n, 4))
    print(f"forward_dynamics_batch: {median_time(lambda: m.forward_dynamics_batch(Q, QD, U), 5) / n * 1e6:.3f} µs per state")

    scenario = ROOT / "examples" / "scenarios" / "paper-ndob-push.toml"
    sc = hz.Scenario.read(scenario)
    runs = [sc.run().summary["compute_seconds"] for _ in range(5)]
    with tempfile.TemporaryDirectory() as d:
        cli = []
        for _ in range(5):
            subprocess.run([BIN, "run", scenario, "--out", d, "--json"], check=True, capture_output=True)
            cli.append(json.loads((Path(d) / "summary.json").read_text())["compute_seconds"])
    print(f"paper NDOB push run (15 s): hz {statistics.median(runs) * 1e3:.1f} ms, CLI {statistics.median(cli) * 1e3:.1f} ms (compute_seconds, medians of 5)")

    if "--dask" in sys.argv:
        from dask.distributed import Client, LocalCluster

        with tempfile.TemporaryDirectory() as d:
            d = Path(d)
            base = (ROOT / "examples" / "scenarios" / "paper-nominal-push.toml").read_text()
            (d / "base.toml").write_text(base)
            (d / "s.toml").write_text(
                'name = "bench"\nscenario = "base.toml"\n[[axis]]\nkey = "observer.kind"\nvalues = ["none", "hybrid"]\n'
                '[[axis]]\nname = "push_N"\nkey = "disturbance[0].profile.magnitude"\nfrom = -1.0\nto = -20.0\nn = 50\n')
            t0 = time.perf_counter()
            subprocess.run([BIN, "sweep", d / "s.toml", "--out", d / "out", "--threads", "2"], check=True, capture_output=True)
            t_cli = time.perf_counter() - t0
            with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as c, Client(c) as client:
                s = hz.Sweep(d / "s.toml")
                s.run(client=client, shards=2)  # warm the workers (import, model load)
                t0 = time.perf_counter()
                s.run(client=client)
                t_dask = time.perf_counter() - t0
            print(f"100-run sweep: CLI 2 threads {t_cli:.2f} s, Dask 2 local workers {t_dask:.2f} s")


if __name__ == "__main__":
    main()
