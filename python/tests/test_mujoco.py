"""hzd-ndob's controller component driving RABBIT in MuJoCo (compliant contact): the model's
MJCF against the model, and the paper's verdicts with stiff contact (issue 20)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import hzd_ndob as hz

import mujoco  # noqa: E402  (tools/test-all installs it from PyPI)

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("mujoco_rabbit", ROOT / "python" / "examples" / "mujoco_rabbit.py")
mr = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mr)


@pytest.fixture(autouse=True)
def _mujoco_log_in_a_temporary_folder(tmp_path, monkeypatch):
    # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory: keep it out of
    # the checkout (every path in these tests is absolute).
    monkeypatch.chdir(tmp_path)


def test_the_mjcf_is_the_model():
    # MuJoCo's mass matrix for q (the block after the base's x, z) and its bias forces equal
    # the model's M and h = C q̇ + G at random states; the feet are where the model puts them.
    m = hz.Model("rabbit")
    mm = mujoco.MjModel.from_xml_string(m.mjcf())
    d = mujoco.MjData(mm)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, qd = rng.uniform(-0.8, 0.8, 5), rng.uniform(-2, 2, 5)
        d.qpos[:] = np.r_[0.3, 0.1, q]
        d.qvel[:] = np.r_[0.0, 0.0, qd]
        mujoco.mj_forward(mm, d)
        M = np.zeros((mm.nv, mm.nv))
        mujoco.mj_fullM(mm, d, M)
        ref = m.dynamics(q, qd)
        np.testing.assert_allclose(M[2:, 2:], ref["M"], atol=1e-12, rtol=0)
        np.testing.assert_allclose(d.qfrc_bias[2:], ref["h"], atol=1e-11, rtol=0)
        foot = d.geom("foot_second").xpos
        np.testing.assert_allclose([foot[0] - 0.3, foot[2] - 0.1], ref["swing_foot"]["p"], atol=1e-12)


def test_stiff_contact_keeps_the_papers_verdict_and_the_hold_rule_matters():
    # solref 0.002 s, 0.5 ms steps, the default gait, 10 s, torques saturated at 150 N·m.
    kw = dict(solref=(0.002, 1.0), timestep=0.0005, duration=10.0)
    walks = {}
    for obs in ("none", "hybrid"):
        r = mr.run("rabbit", obs, 0.0, **kw)
        assert not r["fell"], (obs, r)
        assert r["steps"] >= 18 and abs(r["speed"] / 0.7485 - 1) < 0.03, (obs, r)
        walks[obs] = r
    pushed = mr.run("rabbit", "none", -10.0, **kw)
    assert pushed["fell"] and 3.0 < pushed["fall_time"] < 8.0, pushed
    assert pushed["why"].startswith("stopped walking"), pushed
    r = mr.run("rabbit", "hybrid", -10.0, **kw)
    assert not r["fell"], r
    # Straight through the compliant impact (no jump map, no hold, torques not saturated) the
    # estimate absorbs the impact's Δq̇ and the robot falls without any push; with the paper's
    # map at the switch but no hold, d̂ still absorbs the rest of the compliant impact: over
    # 10× the held estimate's peak, and the walk slows by more than 10 %.
    r = mr.run("rabbit", "hybrid", 0.0, impact="jump", jump="continuous", saturate=False, **kw)
    assert r["fell"] and r["fall_time"] < 2.0, r
    assert walks["hybrid"]["peak_dhat"] < 100.0, walks["hybrid"]
    r = mr.run("rabbit", "hybrid", 0.0, impact="jump", **kw)
    assert r["peak_dhat"] > 10 * walks["hybrid"]["peak_dhat"], (r, walks["hybrid"])
    assert r["fell"] or r["speed"] < 0.9 * walks["hybrid"]["speed"], r


@pytest.mark.parametrize("timeconst", [0.002, 0.005, 0.02])
def test_the_native_floating_plant_on_mujocos_contact_gives_mujocos_verdicts(timeconst):
    # Issue 29's validation: hzd_ndob.floating_walk on MuJoCo's soft contact (the same solref,
    # solimp, μ and foot spheres, MuJoCo's semi-implicit Euler at its 0.5 ms step) against
    # MuJoCo itself running the project's MJCF with the same controller from the same start:
    # 10 s unpushed and under the paper's push, nominal and NDOB (hold rule). Same verdict and
    # step count in every row, mean speed within 3 %, a fall within 0.1 s of MuJoCo's.
    ground = {"contact": {"law": "mujoco", "solref": [timeconst, 1.0]}, "dt": 0.0005,
              "method": "semi_implicit_euler"}
    for obs in ("none", "hybrid"):
        for push in (0.0, -10.0):
            ours = hz.floating_walk("rabbit", "rabbit", ground=ground, duration=10.0, push=push,
                                    observer=obs, eps=0.1, impact="hold", jump="paper",
                                    saturate=True)
            start = (np.array(ours["start"]["q"]), np.array(ours["start"]["qd"]),
                     ours["step_time"])
            theirs = mr.run("rabbit", obs, push, solref=(timeconst, 1.0), timestep=0.0005,
                            duration=10.0, start=start)
            row = (timeconst, obs, push, ours, theirs)
            assert ours["fell"] == theirs["fell"], row
            assert ours["steps"] == theirs["steps"], row
            assert abs(ours["speed"] / theirs["speed"] - 1.0) < 0.03, row
            if ours["fell"]:
                assert abs(ours["time"] - theirs["fall_time"]) < 0.1, row


# RABBIT written independently, as MuJoCo models of it usually are: rooted at the torso on a
# planar base (slides, then a pitch hinge about +y), the swing leg first, hinges about both
# +y and −y. Only the geometry matters here (0.4 m femurs and tibias, straight at zero).
TORSO_ROOTED = """
<mujoco><worldbody>
<body name="torso" pos="0 0 1">
  <joint name="bx" type="slide" axis="1 0 0"/><joint name="bz" type="slide" axis="0 0 1"/>
  <joint name="pitch" type="hinge" axis="0 1 0"/>
  <geom type="sphere" size="0.05" mass="12"/>
  <body name="swing_femur">
    <joint name="swing_hip" type="hinge" axis="0 -1 0"/><geom type="sphere" size="0.03" mass="6.8"/>
    <body name="swing_tibia" pos="0 0 -0.4">
      <joint name="swing_knee" type="hinge" axis="0 1 0"/><geom type="sphere" size="0.03" mass="3.2"/>
      <site name="foot_second" pos="0 0 -0.4"/>
    </body>
  </body>
  <body name="stance_femur">
    <joint name="stance_hip" type="hinge" axis="0 1 0"/><geom type="sphere" size="0.03" mass="6.8"/>
    <body name="stance_tibia" pos="0 0 -0.4">
      <joint name="stance_knee" type="hinge" axis="0 -1 0"/><geom type="sphere" size="0.03" mass="3.2"/>
      <site name="foot_first" pos="0 0 -0.4"/>
    </body>
  </body>
</body>
</worldbody></mujoco>
"""


def test_a_floating_map_from_a_mujoco_models_axes_puts_the_feet_where_mujoco_does():
    # Random MuJoCo states → the model's pinned state through the map → the model's feet
    # (its own kinematics) at MuJoCo's foot sites, and their velocities; a wrong sign or order
    # anywhere would move a foot.
    m = hz.Model("rabbit")
    mm = mujoco.MjModel.from_xml_string(TORSO_ROOTED)
    d = mujoco.MjData(mm)
    fm = hz.FloatingMap.from_mujoco(m, mm, "torso", pitch_joint="pitch")
    assert fm.pitch == "+y"
    rng = np.random.default_rng(31)
    sites = [mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_SITE, n) for n in ("foot_first", "foot_second")]
    for _ in range(20):
        d.qpos[:] = rng.uniform(-0.6, 0.6, mm.nq)
        d.qvel[:] = rng.uniform(-2.0, 2.0, mm.nv)
        mujoco.mj_forward(mm, d)
        q, qd = fm.pinned_mujoco(d)
        base = d.qpos[fm.base_qpos] + np.array([0.0, 1.0, 0.0])  # the body sits 1 m up
        p = hz.pinned_from_floating(m, "torso", base * [1, 1, -1], d.qvel[fm.base_dof] * [1, 1, -1],
                                    q[1:], qd[1:])
        np.testing.assert_allclose(p["q"], q, atol=1e-12)
        for k, s in enumerate(sites):
            np.testing.assert_allclose(p["feet"][k], d.site_xpos[s][[0, 2]], atol=1e-9)
            jac = np.zeros((3, mm.nv))
            mujoco.mj_jacSite(mm, d, jac, None, s)
            np.testing.assert_allclose(p["feet_velocity"][k], (jac @ d.qvel)[[0, 2]], atol=1e-9)
    # A joint MuJoCo does not have is named; an explicit map checks its own input.
    with pytest.raises(hz.Error, match="no MuJoCo hinge for"):
        hz.FloatingMap.from_mujoco(m, mm, "torso", pitch_joint="pitch", names={"stance_knee": "knee"})
    with pytest.raises(hz.Error, match="in your order"):
        hz.FloatingMap(m, "torso", joints=["stance_knee", "stance_hip"])
    with pytest.raises(hz.Error, match="pitch"):
        hz.FloatingMap(m, "torso", pitch="y")


def test_predicted_push_margins_on_mujocos_contact_hold_in_mujoco(tmp_path):
    # Issue 33, item 2: `hz.push_tolerance(ground="mujoco-<τ>")` predicts the largest backward
    # push of the paper's shape (15 s runs) that each controller survives; MuJoCo itself, from
    # the same start with the same controller, survives the prediction less 1 N and does not
    # survive it plus 1 N — so MuJoCo's margin is within 1 N — on the shipped gait and the two
    # of the table (designed for sustained pushes of 13 and 16 N backward), at
    # solref 0.02 s, 0.005 s and 0.002 s. (The full bisection in MuJoCo, in the docs:
    # python/examples/ground_margins.py.)
    gaits = {"rabbit": "rabbit"}
    for b in (13.0, 16.0):
        p = tmp_path / f"push{int(b)}.toml"
        hz.Gait.design("rabbit", speed=0.75, sustained_push=(-b, 10.0)).write(p)
        gaits[f"-{int(b)}"] = str(p)
    grounds = ["mujoco", "mujoco-0.005", "mujoco-0.002"]
    for label, path in gaits.items():
        t = hz.push_tolerance(path, ground=grounds, eps_c=0.1, tol=0.1)
        r = hz.floating_walk("rabbit", path, duration=0.01)
        start = (np.array(r["start"]["q"]), np.array(r["start"]["qd"]), r["step_time"])
        for g, tc in zip(grounds, (0.02, 0.005, 0.002)):
            for obs, name in (("none", "nominal"), ("hybrid", "NDOB")):
                m = float(t[(t.ground == g) & (t.controller == name)].backward.iloc[0])
                for force, walks in ((m - 1.0, True), (m + 1.0, False)):
                    if force <= 0.0:
                        continue
                    run = mr.run(path, obs, -force, solref=(tc, 1.0), timestep=0.0005,
                                 duration=15.0, start=start)
                    assert (not run["fell"]) == walks, (label, g, name, m, force, run)


def test_the_gait_shipped_for_mujocos_default_contact_has_a_robust_contrast_there():
    # Issue 33, items 3 and 5: `rabbit-mujoco` (`gait design --ground mujoco --contrast -10`)
    # in MuJoCo itself at its default contact (solref 0.02 s): the NDOB walks every push of
    # the paper's shape from 8 to 12 N (every 0.5 N); the nominal controller stops under every
    # one from 8 N to the paper's 10 N — the contrast by 2 N on each side, as predicted.
    r = hz.floating_walk("rabbit", "rabbit-mujoco", duration=0.01)
    start = (np.array(r["start"]["q"]), np.array(r["start"]["qd"]), r["step_time"])
    kw = dict(solref=(0.02, 1.0), timestep=0.0005, duration=15.0, start=start)
    cases = [("hybrid", 8.0 + 0.5 * k, True) for k in range(9)]
    cases += [("none", 8.0 + 0.5 * k, False) for k in range(5)]
    for obs, push, walks in cases:
        run = mr.run("rabbit-mujoco", obs, -push, **kw)
        assert (not run["fell"]) == walks, (obs, push, run)


@pytest.mark.parametrize("gait,solref", [("rabbit-mujoco-strict", 0.02), ("rabbit-mujoco-stiff", 0.005)])
def test_the_strict_gaits_keep_their_contrast_in_mujoco_on_every_push_with_a_newton_to_spare(gait, solref):
    # Issue 33, items 3 and 5, strictly: each gait at the ε_c its contrast was designed for (in
    # its [design] table: 0.12 s, 0.16 s) in MuJoCo on its ground (MuJoCo's default contact;
    # stiff contact, solref 0.005 s): the NDOB walks every push from 10 to 13 N, the nominal
    # controller walks unpushed and stops under every push from 7 to 10 N (every 0.5 N here;
    # every 0.05 N in docs/theory.md).
    g = hz.Gait.read(gait)
    assert g.contrast_eps_c in (0.12, 0.16) and hz.Gait.read("rabbit").contrast_eps_c == 0.1
    r = hz.floating_walk("rabbit", gait, duration=0.01)
    start = (np.array(r["start"]["q"]), np.array(r["start"]["qd"]), r["step_time"])
    kw = dict(solref=(solref, 1.0), timestep=0.0005, duration=15.0, start=start,
              eps_c=g.contrast_eps_c)
    cases = [("hybrid", 10.0 + 0.5 * k, True) for k in range(7)]
    cases += [("none", 0.0, True)] + [("none", 7.0 + 0.5 * k, False) for k in range(7)]
    for obs, push, walks in cases:
        run = mr.run(gait, obs, -push, **kw)
        assert (not run["fell"]) == walks, (obs, push, run)
