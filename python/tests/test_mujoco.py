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
