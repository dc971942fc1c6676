"""Push margins on compliant ground: hzd-ndob's prediction against MuJoCo (issue 33, item 2).

    pip install ./python mujoco
    python python/examples/ground_margins.py            # the docs' table (docs/runtime.md)

For each gait (the shipped default and two designed for stronger sustained pushes) and each
MuJoCo contact time constant (solref 0.02 s, MuJoCo's default; 0.005 s; 0.002 s), the largest
backward push of the paper's shape (0 → F over 2–3 s, held to 6 s, 0 at 7 s; 15 s runs) that
the nominal controller and the NDOB (hold rule) survive:
- predicted by `hz.push_tolerance(ground="mujoco-<τ>")`: the floating plant inside hzd-ndob
  on MuJoCo's soft contact, MuJoCo's semi-implicit Euler at 0.5 ms, bisected to 0.1 N;
- bisected in MuJoCo itself (the project's MJCF, `mujoco_rabbit.run`, the same start, the
  same controller every 0.5 ms, torques saturated at the model's 150 N·m) to 0.1 N, starting
  from the bracket [prediction − 2 N, prediction + 2 N] (widened until it brackets).
Prints one row per case and the largest difference.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

import hzd_ndob as hz

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mujoco_rabbit as mr  # noqa: E402

TIMECONSTS = (0.02, 0.005, 0.002)
CONTROLLERS = ("none", "hybrid")
# The gaits of the table: `gait design --sustained-push B,10` for B = −13, −16.
DESIGNS = {"sustained -13,10": (-13.0, 10.0), "sustained -16,10": (-16.0, 10.0)}


def gaits(folder: str) -> dict:
    """Gait label → gait path (the shipped default, and the two designs written in `folder`)."""
    out = {"rabbit": "rabbit"}
    for label, push in DESIGNS.items():
        path = os.path.join(folder, f"push{-int(push[0])}.toml")
        hz.Gait.design("rabbit", speed=0.75, sustained_push=push).write(path)
        out[label] = path
    return out


def start_of(gait: str):
    """The orbit's start in the fixed labelling, and the gait's step time (what the native
    runs start from)."""
    r = hz.floating_walk("rabbit", gait, duration=0.01)
    return np.array(r["start"]["q"]), np.array(r["start"]["qd"]), r["step_time"]


def survives(gait: str, observer: str, timeconst: float, force: float, start) -> bool:
    r = mr.run(gait, observer, -abs(force), solref=(timeconst, 1.0), timestep=0.0005,
               duration=15.0, start=start)
    return not r["fell"]


def mujoco_margin(job) -> tuple:
    """Bisect MuJoCo's margin from the bracket around the prediction."""
    gait, observer, timeconst, predicted, tol = job
    start = start_of(gait)
    lo, hi, runs = max(predicted - 2.0, 0.0), predicted + 2.0, 0
    while lo > 0.0 and not survives(gait, observer, timeconst, lo, start):
        lo, hi, runs = max(lo - 2.0, 0.0), lo, runs + 1
    runs += 1 if lo > 0.0 else 0
    while survives(gait, observer, timeconst, hi, start):
        lo, hi, runs = hi, hi + 2.0, runs + 1
    runs += 1
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        runs += 1
        if survives(gait, observer, timeconst, mid, start):
            lo = mid
        else:
            hi = mid
    return lo, runs


def main() -> int:
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="hzd-ndob-margins-") as tmp:
        paths = gaits(tmp)
        grounds = [f"mujoco-{tc}" if tc != 0.02 else "mujoco" for tc in TIMECONSTS]
        cases = []
        for label, path in paths.items():
            t = hz.push_tolerance(path, ground=grounds, eps_c=0.1, tol=0.1)
            for tc, g in zip(TIMECONSTS, grounds):
                for obs in CONTROLLERS:
                    name = "nominal" if obs == "none" else "NDOB"
                    row = t[(t.ground == g) & (t.controller == name)].iloc[0]
                    cases.append((label, path, obs, tc, float(row.backward)))
        predicted_s = time.time() - t0
        with Pool(2) as pool:
            measured = pool.map(mujoco_margin,
                                [(p, o, tc, pred, 0.1) for (_, p, o, tc, pred) in cases])
    print("gait               solref  controller  hzd-ndob  MuJoCo    difference  MuJoCo runs")
    worst = 0.0
    for (label, _, obs, tc, pred), (m, runs) in zip(cases, measured):
        worst = max(worst, abs(m - pred))
        print(f"{label:18s} {tc:6.3f}  {('NDOB' if obs == 'hybrid' else 'nominal'):10s}  "
              f"{pred:6.2f} N  {m:6.2f} N  {m - pred:+6.2f} N    {runs}")
    print(f"largest difference {worst:.2f} N; predictions {predicted_s:.1f} s, "
          f"all in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
