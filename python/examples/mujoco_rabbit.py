"""RABBIT in MuJoCo (compliant contact, floating base) driven by hzd-ndob's controller component.

    pip install ./python mujoco
    python python/examples/mujoco_rabbit.py [GAIT …]   # the docs' table (docs/runtime.md)

Each gait runs at the controller time constant its contrast was designed for (its `[design]`
table's `contrast_eps_c`; 0.1, the paper's, for the others).

The MJCF comes from the model itself (`hz.Model("rabbit").mjcf(...)`: the same tree rooted at
the first leg's foot on a planar floating base, so MuJoCo's qpos = [x, z, q] holds the model's
coordinates). Every MuJoCo step the controller gets q, qd, a touch-down signal from the swing
foot's contact force, and both feet's speeds and normal forces (for the observer's hold rule),
and returns the four motor torques; the paper's push (0 → F from 2 to 3 s, held to 6 s, 0 at 7 s)
acts at the hip. A run ends when the hip drops below half its standing height, when no step
ends for 3× the orbit's step time (the robot stopped walking), or when the controller refuses
the state.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

import hzd_ndob as hz

ROOT = Path(__file__).resolve().parents[2]


def paper_push(t: float, force: float) -> float:
    """The paper's trapezoid: 0 → force over 2–3 s, held to 6 s, back to 0 at 7 s."""
    if t <= 2.0 or t >= 7.0:
        return 0.0
    if t < 3.0:
        return force * (t - 2.0)
    if t <= 6.0:
        return force
    return force * (7.0 - t)


def orbit_start(gait: str):
    """The orbit's first state (q, qd) and step time, from a 0.6 s simulator run on `gait`."""
    text = (ROOT / "examples" / "scenarios" / "paper-ndob-push.toml").read_text()
    text = text.replace('file = "rabbit"', f'file = "{gait}"').replace("duration = 15.0",
                                                                      "duration = 0.6")
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "start.toml"
        p.write_text(text)
        r = hz.run(p)
    ts = r.timeseries
    row = ts.iloc[0]
    q = row[[c for c in ts.columns if c.startswith("q_")]].to_numpy(float)
    qd = row[[c for c in ts.columns if c.startswith("qd_")]].to_numpy(float)
    return q, qd, float(r.impacts["step_time"].iloc[0])


def run(gait: str = "rabbit", observer: str = "hybrid", push: float = -10.0,
        solref=(0.002, 1.0), timestep: float = 0.0005, duration: float = 10.0,
        impact: str = "hold", jump: str = "paper", foot_radius: float = 0.005,
        saturate: bool = True, start=None, eps_c: float = 0.1) -> dict:
    """One MuJoCo run (the controller's time constant `eps_c`, s); returns fell, fall_time, why, steps, distance, speed, RMS ‖y‖ over the
    controller's calls (rad), and the largest ‖u‖ (N·m) and ‖d̂‖ (N·m) it used. `start`:
    (q, qd, step_time) instead of the orbit's start from a short simulator run."""
    m = hz.Model("rabbit")
    mm = mujoco.MjModel.from_xml_string(m.mjcf(foot_radius=foot_radius, timestep=timestep,
                                               solref=solref))
    d = mujoco.MjData(mm)
    q0, qd0, step_time = orbit_start(gait) if start is None else start
    d.qpos[:] = np.r_[0.0, foot_radius, q0]
    d.qvel[:] = np.r_[0.0, 0.0, qd0]
    mujoco.mj_forward(mm, d)
    c = hz.Controller(m, gait, observer=observer, eps=0.1, eps_c=eps_c, impact=impact,
                      jump=jump, saturate=saturate)
    feet = [mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("foot_first", "foot_second")]
    torso = mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_BODY, "torso")  # its origin is the hip
    hip0 = d.xpos[torso][2]
    stance, steps, last_switch = 0, 0, 0.0
    x0 = d.xpos[torso][0]
    force6 = np.zeros(6)
    vel6 = np.zeros(6)
    fell, why = False, None
    peak_u, peak_dhat, sum_y2, n_y = 0.0, 0.0, 0.0, 0
    while d.time < duration:
        t = d.time
        normal = [0.0, 0.0]
        for i in range(d.ncon):
            con = d.contact[i]
            for k, g in enumerate(feet):
                if g in (con.geom1, con.geom2):
                    mujoco.mj_contactForce(mm, d, i, force6)
                    normal[k] += force6[0]
        speed = [0.0, 0.0]
        for k, g in enumerate(feet):
            # The foot sphere's centre velocity (world frame).
            mujoco.mj_objectVelocity(mm, d, mujoco.mjtObj.mjOBJ_GEOM, g, vel6, 0)
            speed[k] = float(np.linalg.norm(vel6[3:]))
        swing = 1 - stance
        touchdown = normal[swing] > 1.0 and t - last_switch > 0.5 * step_time
        try:
            u = c.step(t, d.qpos[2:], d.qvel[2:], touchdown=touchdown,
                       foot_speed=speed, normal_force=normal)
        except hz.Error as e:
            # A touch-down behind the stance foot: the robot has stopped and rolls back.
            fell, why = True, f"stopped walking: {e}" if "ahead" in str(e) else f"controller: {e}"
            break
        if touchdown:
            stance, steps, last_switch = swing, steps + 1, t
        st = c.status
        peak_u = max(peak_u, float(np.linalg.norm(u)))
        peak_dhat = max(peak_dhat, float(np.linalg.norm(st["dhat"])))
        sum_y2, n_y = sum_y2 + float(st["y"] @ st["y"]), n_y + 1
        d.ctrl[:] = u
        d.qfrc_applied[:] = 0.0
        f = paper_push(t, push)
        if f != 0.0:
            mujoco.mj_applyFT(mm, d, np.array([f, 0.0, 0.0]), np.zeros(3), d.xpos[torso].copy(),
                              torso, d.qfrc_applied)
        mujoco.mj_step(mm, d)
        if d.xpos[torso][2] < 0.5 * hip0:
            fell, why = True, "the hip fell below half its height"
            break
        if d.time - last_switch > 3.0 * step_time:
            fell, why = True, "stopped walking (no step for 3× the orbit's step time)"
            break
        if not np.all(np.isfinite(d.qpos)):
            fell, why = True, "MuJoCo's state is not finite"
            break
    dist = d.xpos[torso][0] - x0
    return dict(fell=fell, fall_time=d.time if fell else None, why=why, steps=steps,
                distance=dist, speed=dist / d.time if d.time > 0 else 0.0, peak_u=peak_u,
                peak_dhat=peak_dhat, rms_y=(sum_y2 / max(n_y, 1)) ** 0.5)


def main() -> int:
    print("gait              solref   controller  no push                 push −10 N")
    for gait in sys.argv[1:] or ("rabbit", "rabbit-efficient", "rabbit-mujoco"):
        for tc in (0.02, 0.005, 0.002):
            for obs in ("none", "hybrid"):
                row = []
                for push in (0.0, -10.0):
                    r = run(gait, obs, push, solref=(tc, 1.0), duration=15.0,
                            eps_c=hz.Gait.read(gait).contrast_eps_c)
                    row.append(f"fell {r['fall_time']:.2f} s" if r["fell"]
                               else f"walks {r['steps']} steps {r['speed']:.3f} m/s "
                                    f"RMS|y| {r['rms_y']:.2e}")
                print(f"{gait:17s} {tc:6.3f}   {('NDOB' if obs == 'hybrid' else 'nominal'):10s}  "
                      f"{row[0]:40s}  {row[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
