"""RABBIT on MuJoCo's soft contact inside hzd-ndob, without MuJoCo (`hzd_ndob.floating_walk`):
the table of docs/runtime.md, "The same inside hzd-ndob".

    pip install ./python
    python python/examples/floating_ground.py [GAIT …]    # default: rabbit rabbit-efficient rabbit-mujoco

Each gait runs at the controller time constant its contrast was designed for
(`hz.Gait.contrast_eps_c`: 0.1, the paper's, for gaits without one).

For each gait, contact time constant (`solref`) and controller: 15 s unpushed and under the
paper's push with MuJoCo's semi-implicit Euler at its 0.5 ms step, and the push again converged
in the step (RK4 at 0.1 ms; the controller every 0.5 ms in both).
"""

import sys

import hzd_ndob as hz


def main() -> None:
    gaits = sys.argv[1:] or ["rabbit", "rabbit-efficient", "rabbit-mujoco"]
    print("| gait | `solref` | controller | no push | paper's push, −10 N | push, RK4 at 0.1 ms |")
    print("| --- | --- | --- | --- | --- | --- |")
    for gait in gaits:
        for tc in (0.02, 0.005, 0.002):
            for obs in ("none", "hybrid"):
                cells = []
                for method, dt, pushes in (("semi_implicit_euler", 5e-4, (0.0, -10.0)),
                                           ("rk4", 1e-4, (-10.0,))):
                    ground = {"contact": {"law": "mujoco", "solref": [tc, 1.0]}, "dt": dt,
                              "control_period": 5e-4, "method": method}
                    for push in pushes:
                        r = hz.floating_walk("rabbit", gait, ground=ground, duration=15.0,
                                             push=push, observer=obs, eps=0.1, impact="hold",
                                             jump="paper", saturate=True,
                                             eps_c=hz.Gait.read(gait).contrast_eps_c)
                        cells.append(f"falls {r['time']:.2f} s" if r["fell"] else
                                     f"walks, {r['steps']} steps, {r['speed']:.3f} m/s")
                name = "NDOB" if obs == "hybrid" else "nominal"
                print(f"| `{gait}` | {tc} s | {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
