"""Which observer setting matters for the push margin on compliant ground (issue 33, item 4).

    pip install ./python
    python python/examples/impact_window.py            # the docs' table (docs/runtime.md)

The NDOB's largest backward push of the paper's shape (15 s runs, bisected to 0.1 N) on
MuJoCo's default contact (solref 0.02 s, MuJoCo's semi-implicit Euler at 0.5 ms, the
controller every step, torques saturated at 150 N·m; `hz.floating_walk`), on the shipped
`rabbit` and `rabbit-mujoco` gaits, with one setting changed at a time from the defaults
(ε = 0.1, the hold rule: held from the switch until the new stance foot is slower than
0.05 m/s and at most 0.03 s; the paper's jump map at the switch): the hold's longest time, its
foot-speed threshold, the observer's ε, and no hold (the jump map, then on through the
compliant impact). The nominal controller's and the ideal compensation's margins are the
reference: the ideal compensation needs no impact rule.
"""

from __future__ import annotations

import sys
import time

import hzd_ndob as hz

GROUND = {"contact": {"law": "mujoco", "solref": [0.02, 1.0]}, "dt": 0.0005,
          "method": "semi_implicit_euler"}
DEFAULTS = dict(observer="hybrid", eps=0.1, impact="hold", jump="paper", saturate=True)
SETTINGS = [("defaults", {})]
SETTINGS += [(f"hold_max_time {t}", {"hold_max_time": t}) for t in (0.01, 0.06, 0.1)]
SETTINGS += [(f"hold_foot_speed {v}", {"hold_foot_speed": v}) for v in (0.02, 0.1, 0.2)]
SETTINGS += [(f"eps {e}", {"eps": e}) for e in (0.03, 0.3)]
SETTINGS += [("eps 0.03, hold_max_time 0.1", {"eps": 0.03, "hold_max_time": 0.1})]
SETTINGS += [(f"jump {j} (held)", {"jump": j})
             for j in ("continuous", "force_reestimate", "paper_predicted")]
SETTINGS += [("no hold (jump map, then on)", {"impact": "jump"})]
SETTINGS += [("nominal (no observer)", {"observer": "none"})]
SETTINGS += [("ideal compensation", {"observer": "ideal"})]


def walks(gait: str, options: dict, force: float) -> bool:
    return not hz.floating_walk("rabbit", gait, ground=GROUND, duration=15.0, push=-force,
                                **{**DEFAULTS, **options})["fell"]


def margin(gait: str, options: dict, tol: float = 0.1, hi: float = 40.0) -> float:
    lo = 0.0
    if walks(gait, options, hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if walks(gait, options, mid):
            lo = mid
        else:
            hi = mid
    return lo


def main() -> int:
    t0 = time.time()
    gaits = ("rabbit", "rabbit-mujoco")
    print("setting                        " + "  ".join(f"{g:>14s}" for g in gaits))
    for label, options in SETTINGS:
        row = [margin(g, options) for g in gaits]
        print(f"{label:30s} " + "  ".join(f"{m:12.2f} N" for m in row))
    print(f"in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
