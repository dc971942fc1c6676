"""The Python package against the CLI: the same numbers (equal, not close), sweeps on Dask equal
to local ones, errors as `hz.Error` (a ValueError) with the CLI's words."""

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import hzd_ndob as hz

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("HZD_NDOB_BIN", ROOT / "target" / "release" / "hzd-ndob"))
Q = [0.2, 0.3, -0.4, -0.3, 0.4]
QD = [-0.8, 0.5, 0.4, 1.0, -1.5]


def cli(*args, cwd=ROOT):
    if not BIN.exists():
        pytest.fail(f"{BIN} not found: build it with `cargo build --release` (or set HZD_NDOB_BIN)")
    o = subprocess.run([str(BIN), *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert o.returncode == 0, o.stderr
    return o.stdout


def same(a, b):
    """Equal as the CLI's JSON values: arrays to lists, exactly."""
    if isinstance(a, np.ndarray):
        a = a.tolist()
    if isinstance(a, dict):
        assert set(a) == set(b), (set(a) ^ set(b))
        for k in a:
            same(a[k], b[k])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            same(x, y)
    else:
        assert a == b, (a, b)


def test_dynamics_and_impact_equal_the_cli():
    m = hz.Model("rabbit")
    assert m.nq == 5 and m.joints[0] == "stance_pivot"
    fmt = lambda v: ",".join(repr(x) for x in v)
    same(m.dynamics(Q, QD), json.loads(cli("model", "dynamics", "--model", "rabbit", "--q", fmt(Q), "--qd", fmt(QD), "--json")))
    qi, qdi = [0.25, 0.0, -0.25, -0.25, 0.0], [1.2, 0.0, -1.2, -0.5, 0.8]
    same(m.impact(qi, qdi), json.loads(cli("model", "impact", "--model", "rabbit", "--q", fmt(qi), "--qd", fmt(qdi), "--json")))


def test_forward_dynamics_solves_the_equations_of_motion():
    m = hz.Model("rabbit")
    u = np.array([3.0, -2.0, 1.0, 0.5])
    qdd = m.forward_dynamics(Q, QD, u)
    d = m.dynamics(Q, QD)
    # M q̈ + h = B u, with M and h from the CLI's report.
    assert np.allclose(d["M"] @ qdd + d["h"], d["B"] @ u, rtol=0, atol=1e-10)
    rng = np.random.default_rng(3)
    QQ, QQD, UU = rng.normal(0, 0.3, (50, 5)), rng.normal(0, 1, (50, 5)), rng.normal(0, 5, (50, 4))
    batch = m.forward_dynamics_batch(QQ, QQD, UU)
    assert batch.shape == (50, 5)
    for k in range(50):
        assert np.array_equal(batch[k], m.forward_dynamics(QQ[k], QQD[k], UU[k]))


def test_a_scenario_run_is_the_cli_run(tmp_path):
    path = ROOT / "examples" / "scenarios" / "paper-ndob-push.toml"
    r = hz.run(path)
    assert not r.fell and r.summary["run"]["steps"] == 28
    cli("run", path, "--out", tmp_path)
    want = json.loads((tmp_path / "summary.json").read_text())
    for s in (want, r.summary):
        s.pop("compute_seconds")
    assert r.summary == want
    assert r.timeseries.equals(pd.read_csv(tmp_path / "timeseries.csv"))
    assert r.impacts.equals(pd.read_csv(tmp_path / "impacts.csv"))
    assert r.units["t"] == "s" and r.units["qd_stance_knee"] == "rad/s" and r.units["u_swing_hip"] == "N·m"
    # The units are the CLI's sidecars'.
    for name, frame in [("timeseries", r.timeseries), ("impacts", r.impacts)]:
        sidecar = json.loads((tmp_path / f"{name}.units.json").read_text())
        assert list(sidecar) == list(frame.columns)
        assert all(r.units[c] == u for c, u in sidecar.items())
    # The same scenario from a dict.
    d = {"name": "from-python", "duration": 3.0, "gait": {"file": "rabbit"},
         "observer": {"kind": "hybrid", "eps": 0.1},
         "disturbance": [{"kind": "force", "frame": "hip", "direction": [1.0, 0.0],
                          "profile": {"kind": "trapezoid", "start": 1.0, "full": 1.5, "hold_end": 2.0, "end": 2.5, "magnitude": -5.0}}],
         "output": {"rate": 100.0, "plots": False, "animation": "none"}}
    r2 = hz.Scenario.from_dict(d).run()
    assert r2.summary["scenario"] == "from-python" and len(r2.timeseries) == 301


def small_sweep(tmp_path):
    base = (ROOT / "examples" / "scenarios" / "paper-nominal-push.toml").read_text()
    (tmp_path / "base.toml").write_text(base.replace("duration = 15.0", "duration = 6.0"))
    (tmp_path / "s.toml").write_text(
        'name = "small"\nscenario = "base.toml"\n'
        '[[axis]]\nkey = "observer.kind"\nvalues = ["none", "hybrid"]\n'
        '[[axis]]\nname = "push_N"\nkey = "disturbance[0].profile.magnitude"\nfrom = -2.0\nto = -20.0\nn = 7\n')
    return tmp_path / "s.toml"


def test_a_sweep_is_the_cli_sweep_and_dask_gives_the_same_table(tmp_path):
    path = small_sweep(tmp_path)
    s = hz.Sweep(path)
    assert len(s) == 14
    local = s.run()
    cli("sweep", path, "--out", tmp_path / "out")
    assert local.equals(pd.read_csv(tmp_path / "out" / "runs.csv"))
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = s.run(client=client, shards=5)
        # A worker that fails (here: the sweep file is gone) raises, with its message.
        gone = hz.Sweep(path)
        path.unlink()
        with pytest.raises(hz.Error, match="failed on a Dask worker.*s.toml"):
            gone.run(client=client, shards=2)
    assert on_dask.equals(local)
    assert on_dask.to_csv(index=False) == local.to_csv(index=False)


def test_bad_input_raises_value_errors_in_words(tmp_path):
    assert issubclass(hz.Error, ValueError)
    with pytest.raises(hz.Error, match="unknown model 'robbit'"):
        hz.Model("robbit")
    m = hz.Model("rabbit")
    with pytest.raises(hz.Error, match=r"q: expected shape \(5,\), got \(4,\)"):
        m.dynamics([0.0] * 4, QD)
    with pytest.raises(hz.Error, match="finite"):
        m.forward_dynamics([0, 0, np.nan, 0, 0], QD, [0, 0, 0, 0])
    with pytest.raises(hz.Error, match="qd: expected 5 numbers"):
        m.impact(Q, ["a", "b", "c", "d", "e"])
    with pytest.raises(hz.Error, match=r"U: expected shape \(3, 4\)"):
        m.forward_dynamics_batch(np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((3, 3)))
    bad = (ROOT / "examples" / "scenarios" / "paper-ndob-push.toml").read_text().replace('frame = "hip"', 'frame = "elbow"')
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(hz.Error, match=r"bad.toml:\d+:\d+: disturbance\[0\].frame: 'elbow' is not a frame"):
        hz.run(tmp_path / "bad.toml")
    with pytest.raises(hz.Error, match="no-such.toml"):
        hz.run(tmp_path / "no-such.toml")


def test_forward_dynamics_checks_what_goes_straight_to_rust():
    m = hz.Model("rabbit")
    good = np.zeros(5)
    with pytest.raises(hz.Error, match=r"q: expected shape \(5,\), got \(4,\)"):
        m.forward_dynamics(np.zeros(4), good, np.zeros(4))
    with pytest.raises(hz.Error, match="u: every entry must be a finite number"):
        m.forward_dynamics(good, good, np.array([0.0, np.inf, 0.0, 0.0]))
    # Lists, integers and strided views take the checked path and give the same numbers.
    a = m.forward_dynamics(np.array(Q), np.array(QD), np.array([1.0, 2.0, 3.0, 4.0]))
    b = m.forward_dynamics(Q, QD, [1, 2, 3, 4])
    c = m.forward_dynamics(np.array([Q, Q]).T[:, 0], np.array(QD), np.arange(1, 5))
    assert np.array_equal(a, b) and np.array_equal(a, c)
    with pytest.raises(hz.Error, match=r"q: expected shape \(5,\), got \(2, 5\)"):
        m.forward_dynamics(np.zeros((2, 5)), good, np.zeros(4))


def test_gaits_read_design_analyze_and_write_as_the_cli(tmp_path):
    g = hz.Gait.read("rabbit")
    assert g.model == "rabbit"
    want = json.loads(cli("gait", "analyze", "rabbit", "--json"))
    assert g.analyze() == want
    # Proposition 6 numerically: the extended map of robot and NDOB, at another ε and jump map.
    assert want["observer_stability"]["stable"] is True
    slow = g.analyze(eps=np.float64(5.0), jump="continuous")
    assert slow == json.loads(cli("gait", "analyze", "rabbit", "--eps", "5", "--jump", "continuous", "--json"))
    assert slow["observer_stability"]["fixed_estimate"] > 1.0
    assert slow["observer_stability"]["eps_range"]["low"]["kind"] == "found"
    with pytest.raises(hz.Error, match="eps"):
        g.analyze(eps=float("nan"))
    with pytest.raises(hz.Error, match="jump"):
        g.analyze(jump="bogus")
    # A design for the example robot from its URDF, written, read back and analysed as a file.
    walker = ROOT / "examples" / "own-robot" / "walker.toml"
    d = hz.Gait.design(hz.Model(walker), speed=0.7)
    assert not d.design_info["violations"] and "SLSQP" in d.design_info["status"]
    assert abs(d.design_info["metrics"]["speed"] / 0.7 - 1) <= 0.002 + 1e-12
    d.write(tmp_path / "gaits" / "walker.toml")
    back = hz.Gait.read(tmp_path / "gaits" / "walker.toml")
    assert Path(back.model).resolve() == walker.resolve()
    assert back.analyze(poincare=False) == json.loads(
        cli("gait", "analyze", tmp_path / "gaits" / "walker.toml", "--no-poincare", "--json"))
    # The CLI designs the same gait from the same settings.
    cli("gait", "design", "--model", walker, "--speed", "0.7", "--out", tmp_path / "cli.toml")
    a = hz.Gait.read(tmp_path / "cli.toml").analyze(poincare=False)
    assert a["metrics"] == back.analyze(poincare=False)["metrics"]
    # The closed loop of the design is checked at eps_c, as the CLI's design does.
    assert d.design_info["closed_loop"]["stable"] is True
    cli_json = json.loads(cli("gait", "design", "--model", walker, "--speed", "0.7", "--json"))
    assert d.design_info["closed_loop"] == cli_json["closed_loop"]
    with pytest.warns(UserWarning, match="unstable at eps_c = 0.3 s"):
        u = hz.Gait.design("rabbit", eps_c=0.3)
    assert u.design_info["closed_loop"]["stable"] is False
    assert 0.15 < u.design_info["closed_loop"]["stable_eps_c_below"] < 0.3
    with pytest.raises(hz.Error, match="eps_c"):
        hz.Gait.design("rabbit", eps_c=0.0)
    with pytest.raises(hz.Error, match="unknown design option 'sped'"):
        hz.Gait.design("rabbit", sped=0.7)
    with pytest.raises(hz.Error, match="degree = 20"):
        hz.Gait.design("rabbit", degree=20)
    # Pushes both ways: the shipped default rabbit is this design.
    both = hz.Gait.design("rabbit", sustained_push=(-10, 10))
    shipped = hz.Gait.read("rabbit").analyze(poincare=False)
    assert abs(both.design_info["metrics"]["cost"] - shipped["metrics"]["cost"]) < 1e-6
    assert shipped["ground_limit_forward"]["force"] >= 10
    with pytest.raises(hz.Error, match="sustained_push"):
        hz.Gait.design("rabbit", sustained_push=(5, 10))
    # min_sustained_push = F is sustained_push = (-F, 0); not both.
    back_only = hz.Gait.design("rabbit", min_sustained_push=10)
    assert back_only.design_info["metrics"] == hz.Gait.design("rabbit", sustained_push=(-10, 0)).design_info["metrics"]
    with pytest.raises(hz.Error, match="not both"):
        hz.Gait.design("rabbit", min_sustained_push=10, sustained_push=(-10, 10))


def test_the_example_script_runs(tmp_path):
    pytest.importorskip("matplotlib")
    script = ROOT / "python" / "examples" / "fig5_and_survival.py"
    o = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True)
    assert o.returncode == 0, o.stderr
    assert (tmp_path / "fig5.png").stat().st_size > 10_000
    assert (tmp_path / "survival.png").stat().st_size > 10_000
    assert "64 runs" in o.stdout, o.stdout


def test_reproduce_writes_what_the_cli_writes(tmp_path):
    summary = hz.reproduce(out=tmp_path / "py")
    cli("reproduce", "--out", tmp_path / "cli")
    want = json.loads((tmp_path / "cli" / "summary.json").read_text())
    for s in (summary, want):
        s.pop("compute_seconds")
    same(summary, want)
    assert [r["name"] for r in summary["runs"]] == [
        "nominal, no push", "nominal, push", "NDOB, push", "NDOB, no push"]
    assert summary["runs"][1]["fell"] and not summary["runs"][2]["fell"]
    for f in ["nominal_no_push", "nominal_push", "ndob_push", "ndob_no_push"]:
        for suffix in [".csv", "_impacts.csv"]:
            name = f + suffix
            assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    for name in ["fig5.png", "fig5.svg", "fig6.png", "fig6.svg", "animation.html"]:
        assert (tmp_path / "py" / name).stat().st_size > 1000, name
    with pytest.raises(hz.Error, match="jump: unknown variant `sideways`"):
        hz.reproduce(out=tmp_path / "bad", jump="sideways")
    with pytest.raises(hz.Error, match=r"eps: -1 is not allowed: the observer's ε \(s\) must be in \[1e-6, 1e6\]"):
        hz.reproduce(out=tmp_path / "bad", eps=-1)
    with pytest.raises(hz.Error, match="five-link RABBIT experiment.*three-link"):
        hz.reproduce(out=tmp_path / "bad", gait="three-link")
    assert not (tmp_path / "bad").exists()


def test_a_sweep_with_a_progress_bar_gives_the_same_table(tmp_path, capsys):
    path = small_sweep(tmp_path)
    plain = hz.Sweep(path).run()
    shown = hz.Sweep(path).run(progress=True)
    assert shown.equals(plain)
    err = capsys.readouterr().err
    assert "14/14" in err, err


def test_the_controller_component_walks_a_pinned_rabbit_and_refuses_bad_input():
    # The component against the CLI's own numbers: at the orbit's start its torques are the
    # nominal controller's, which the gait report gives as the orbit's first torques (u_n on
    # the orbit, no disturbance, d̂ = 0 at the first sample).
    m = hz.Model("rabbit")
    c = hz.Controller(m, "rabbit", observer="hybrid", eps=0.1, impact="hold")
    nominal = hz.Controller(m, hz.Gait.read("rabbit"), observer="none")
    g = hz.run(ROOT / "examples" / "scenarios" / "paper-ndob-push.toml")
    row = g.timeseries.iloc[0]
    q = row[[k for k in g.timeseries.columns if k.startswith("q_")]].to_numpy(float)
    qd = row[[k for k in g.timeseries.columns if k.startswith("qd_")]].to_numpy(float)
    u_run = row[[k for k in g.timeseries.columns if k.startswith("u_")]].to_numpy(float)
    u = c.step(0.0, q, qd)
    assert u.shape == (4,)
    np.testing.assert_allclose(u, nominal.step(0.0, q, qd), atol=1e-12)
    np.testing.assert_allclose(u, u_run, atol=1e-9)
    # The generalized-momentum observer by name, its settings checked by it.
    mo = hz.Controller(m, "rabbit", observer="momentum", eps=0.1, reset=True)
    np.testing.assert_allclose(mo.step(0.0, q, qd), u, atol=1e-12)
    with pytest.raises(hz.Error, match="reset"):
        hz.Controller(m, "rabbit", observer="momentum", reset="yes")
    # The extended-state observer likewise; on the orbit (no disturbance) all agree.
    eo = hz.Controller(m, "rabbit", observer="eso", eps=0.1, at_impact="zero")
    np.testing.assert_allclose(eo.step(0.0, q, qd), u, atol=1e-12)
    with pytest.raises(hz.Error, match="at_impact"):
        hz.Controller(m, "rabbit", observer="eso", at_impact="keep")
    # And the Kalman filter.
    ko = hz.Controller(m, "rabbit", observer="kalman", eps=0.1, prior=10.0, impact_variance=5.0)
    np.testing.assert_allclose(ko.step(0.0, q, qd), u, atol=1e-12)
    with pytest.raises(hz.Error, match="prior"):
        hz.Controller(m, "rabbit", observer="kalman", prior=-1.0)
    # And the extended Kalman filter on [q, q̇, d] (the component is its clock).
    xo = hz.Controller(m, "rabbit", observer="ekf", eps=0.1, q_noise=1e-4, qd_noise=1e-3)
    np.testing.assert_allclose(xo.step(0.0, q, qd), u, atol=1e-12)
    with pytest.raises(hz.Error, match="qd_noise"):
        hz.Controller(m, "rabbit", observer="ekf", qd_noise=0.0)
    st = c.status
    assert st["stance"] == "first" and not st["switched"] and st["dhat"].shape == (5,)
    with pytest.raises(hz.Error, match="finite"):
        c.step(0.001, np.full(5, np.nan), qd)
    with pytest.raises(hz.Error, match="does not follow"):
        c.step(0.0, q, qd)
    with pytest.raises(hz.Error, match="ahead"):
        c.step(0.001, q, qd, touchdown=True)
    with pytest.raises(hz.Error, match="unknown field `epss`"):
        hz.Controller(m, "rabbit", epss=0.1)
    with pytest.raises(hz.Error, match="expected shape"):
        c.step(0.001, q[:4], qd)
    # A floating base back to pinned coordinates: the stance foot at the origin at rest.
    # A floating base to pinned coordinates: the joints kept, the first foot where the torso
    # frame (as the model's kinematics place it) says, and a shifted base shifts the feet.
    p = hz.pinned_from_floating(m, "torso", [0.3, 0.9, 0.1], [0.7, 0.0, 0.2], q[1:], qd[1:])
    np.testing.assert_allclose(p["q"][1:], q[1:])
    np.testing.assert_allclose(p["qd"][1:], qd[1:])
    torso = np.array(m.dynamics(p["q"], p["qd"])["frames"]["torso"])
    np.testing.assert_allclose(p["feet"][0], np.array([0.3, 0.9]) - torso, atol=1e-12)
    p2 = hz.pinned_from_floating(m, "torso", [1.3, 0.9, 0.1], [0.7, 0.0, 0.2], q[1:], qd[1:])
    np.testing.assert_allclose(p2["feet"] - p["feet"], [[1.0, 0.0], [1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(p2["q"], p["q"])
    with pytest.raises(hz.Error, match="no frame 'pelvis'"):
        hz.pinned_from_floating(m, "pelvis", [0.0] * 3, [0.0] * 3, q[1:], qd[1:])
    # And back: the second leg in stance at x = 2 m, round trip to the fixed labelling.
    f = hz.floating_from_pinned(m, "torso", "second", q, qd, foot=(2.0, 0.0))
    back = hz.pinned_from_floating(m, "torso", f["base"], f["base_rate"], f["joints"],
                                   f["joint_rates"])
    np.testing.assert_allclose(back["feet"][1], [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(back["feet_velocity"][1], [0.0, 0.0], atol=1e-12)
    with pytest.raises(hz.Error, match="expected \"first\" or \"second\""):
        hz.floating_from_pinned(m, "torso", "left", q, qd)


def test_options_of_any_numeric_type_and_nan_as_errors(tmp_path):
    """Issue 32: option values may be numpy scalars; NaN and infinities, and a `touchdown` that
    is not a bool, are `hz.Error`; `Scenario.from_dict` quotes every key (a key is only ever a
    key) and writes any Unicode."""
    m = hz.Model("rabbit")
    a = hz.Controller(m, "rabbit", eps=np.float32(0.25), eps_c=np.float64(0.1))
    b = hz.Controller(m, "rabbit", eps=0.25, eps_c=0.1)
    g = hz.Gait.read("rabbit")
    q, qd = np.array(Q), np.array(QD)
    assert np.array_equal(a.step(0.0, q, qd), b.step(0.0, q, qd))
    for bad in [np.nan, float("inf"), np.float32("nan")]:
        with pytest.raises(hz.Error, match="Controller option eps: .* is not a finite number"):
            hz.Controller(m, "rabbit", eps=bad)
    with pytest.raises(hz.Error, match="Controller option eps: a value must be"):
        hz.Controller(m, "rabbit", eps=object())
    with pytest.raises(hz.Error, match="touchdown: must be True or False, got 'no'"):
        a.step(0.001, q, qd, touchdown="no")
    with pytest.raises(hz.Error, match="foot_speed: every entry must be a finite number"):
        a.step(0.001, q, qd, foot_speed=[np.nan, 0.0])
    # A key with a newline, a quote or a bracket stays one key (here an unknown one, refused by
    # name); text outside the BMP goes through as it is.
    base = {"name": "x", "duration": 0.2, "model": {"name": "rabbit"}, "gait": {"file": "rabbit"},
            "controller": {"eps_c": np.float64(0.1)}, "observer": {"kind": "none"},
            "output": {"rate": 0.0, "plots": False, "animation": "none"}}
    ok = hz.Scenario.from_dict(dict(base, description="walks \U0001F916 \u00e9\u007f"))
    assert "\U0001F916" in ok.text
    for key in ['duration = 1e9\n[x', 'a"b', "a]b"]:
        with pytest.raises(hz.Error, match="unknown field"):
            hz.Scenario.from_dict(dict(base, **{key: 1}))
    with pytest.raises(hz.Error, match=r"scenario.controller.eps_c: nan is not a finite number"):
        hz.Scenario.from_dict(dict(base, controller={"eps_c": float("nan")}))
    del g


def test_floating_walk_refuses_a_ground_it_cannot_use_with_the_key():
    with pytest.raises(hz.Error, match="unknown field `solrf`"):
        hz.floating_walk(ground={"contact": {"law": "mujoco", "solrf": [0.02, 1.0]}})
    with pytest.raises(hz.Error, match=r"contact.solref\[0\]: 0.0005 .* twice the integration step"):
        hz.floating_walk(ground={"contact": {"law": "mujoco", "solref": [0.0005, 1.0]}})
    with pytest.raises(hz.Error, match="contact.mu"):
        hz.floating_walk(ground={"contact": {"law": "compliant", "mu": 0.0}})
    with pytest.raises(hz.Error, match="ground.dt"):
        hz.floating_walk(ground={"dt": float("nan")})
    with pytest.raises(hz.Error, match="q0: expected 5 numbers"):
        hz.floating_walk(start=([0.0] * 4, [0.0] * 4), duration=0.1)
    # A short unpushed run on MuJoCo's default contact walks and reports its numbers.
    r = hz.floating_walk(duration=1.0)
    assert not r["fell"] and r["steps"] >= 1 and 0.3 < r["speed"] < 1.0, r


def test_floating_walk_on_rigid_ground_sticks_or_slips_by_its_friction():
    # With the gait's friction the feet stick and the walk is the pinned orbit's speed; at
    # mu = 0.3 they slide after touch-downs and the robot walks on, slower.
    firm = hz.floating_walk(ground={"contact": {"law": "rigid"}}, duration=5.0)
    slippery = hz.floating_walk(ground={"contact": {"law": "rigid", "mu": 0.3}}, duration=5.0)
    a = hz.Gait.read("rabbit").analyze()
    rigid_speed = a["step_length"] / a["step_time"]
    assert not firm["fell"] and firm["slip_time"] == 0.0, firm
    assert firm["speed"] == pytest.approx(rigid_speed, rel=0.01)
    assert not slippery["fell"] and slippery["slip_time"] > 0.01, slippery
    assert slippery["distance"] < firm["distance"]
    with pytest.raises(hz.Error, match="plant.method|RK4"):
        hz.floating_walk(ground={"contact": {"law": "rigid"}, "method": "semi_implicit_euler"})
    with pytest.raises(hz.Error, match="contact.mu"):
        hz.floating_walk(ground={"contact": {"law": "rigid", "mu": 0.0}})


def test_a_floating_scenario_runs_from_python_as_from_the_cli(tmp_path):
    # The floating plant from a scenario file: the same numbers as hz.floating_walk with the
    # same ground and controller, its own time-series columns with their units.
    text = (ROOT / "examples" / "scenarios" / "floating-mujoco-push.toml").read_text()
    path = tmp_path / "f.toml"
    path.write_text(text.replace("duration = 15.0", "duration = 8.0"))
    r = hz.run(path)
    assert r.summary["plant"] == "floating" and not r.fell
    ts = r.timeseries
    assert list(ts.columns[:5]) == ["t", "step", "stance", "base_x", "base_z"]
    assert len(ts) == 1600 and set(ts["stance"]) == {1, 2}
    assert r.units["base_z"] == "m" and r.units["grf_first_n"] == "N"
    assert list(r.impacts.columns) == ["step", "t", "step_time", "step_length", "stance"]
    w = hz.floating_walk(ground={"contact": {"law": "mujoco", "solref": [0.002, 1.0]},
                                 "dt": 0.0005, "method": "semi_implicit_euler"},
                         duration=8.0, push=-10.0, observer="hybrid", eps=0.1, impact="hold",
                         saturate=True)
    assert w["steps"] == r.summary["run"]["steps"] == len(r.impacts)
    assert w["distance"] == r.summary["run"]["distance"]


def test_the_controllers_saturate_takes_a_number():
    c = hz.Controller("rabbit", "rabbit", observer="none", saturate=20.0)
    m = hz.Model("rabbit")
    q0 = np.array([0.0294, -0.415, 0.521, 0.0386, 0.170]) + np.array([0, 0.3, -0.3, 0.3, -0.3])
    u = c.step(0.0, q0, np.zeros(5))
    assert np.all(np.abs(u) <= 20.0 + 1e-12) and np.max(np.abs(u)) == pytest.approx(20.0)
    with pytest.raises(hz.Error, match="saturate = -3"):
        hz.Controller("rabbit", "rabbit", saturate=-3)
    del m


def test_the_controllers_defaults_saturate_and_an_absurd_torque_is_an_error():
    # By default the model's limits clamp the torques (RABBIT: 150 N·m); a state whose torques
    # come out beyond 100 × the limit is refused, naming the joint.
    m = hz.Model("rabbit")
    q0 = np.array([0.0294, -0.415, 0.521, 0.0386, 0.170])
    unclamped = hz.Controller(m, "rabbit", observer="none", saturate=False)
    clamped = hz.Controller(m, "rabbit", observer="none")
    qd = np.array([-1.0, 3.0, -3.0, 3.0, -3.0]) * 4
    u_free = unclamped.step(0.0, q0, qd)
    assert np.max(np.abs(u_free)) > 150.0
    u = clamped.step(0.0, q0, qd)
    np.testing.assert_allclose(u, np.clip(u_free, -150.0, 150.0))
    with pytest.raises(hz.Error, match="at joint 'stance_.*beyond the sanity bound"):
        clamped.step(0.001, q0, qd * 1e3)
    assert np.array_equal(clamped.step(0.002, q0, qd), u)


def test_push_tolerance_on_a_ground_is_the_clis_and_bad_grounds_are_errors(tmp_path):
    # Issue 33, item 1: the same margins as `push-tolerance --ground` (equal, not close), the
    # rigid model first; a designed gait in memory works; a dict is a [plant] table.
    out = tmp_path / "tol.json"
    cli("push-tolerance", "--gaits", "rabbit", "--eps-c", "0.1", "--tol", "0.5", "--max", "20",
        "--ground", "mujoco-0.002", "--out", out)
    want = json.loads(out.read_text())["tables"][0]["grounds"]
    t = hz.push_tolerance("rabbit", ground="mujoco-0.002", eps_c=0.1, tol=0.5, max=20)
    assert list(t.ground.unique()) == ["rigid", "mujoco-0.002"]
    for g in want:
        for r in g["rows"]:
            label = {"none": "nominal", "hybrid": "NDOB"}[r["observer"]] if r["observer"] != "ideal" else "ideal"
            row = t[(t.ground == g["ground"]) & (t.controller == label)].iloc[0]
            assert row.backward == r["backward"] and row.forward == r["forward"], (g, r)
            assert row.speed == g["unpushed"]["speed"] and row.runs == r["runs"]
    a = hz.Gait.read("rabbit").analyze(poincare=False, ground={"name": "stiff", "contact": {
        "law": "mujoco", "solref": [0.002, 1.0]}, "dt": 0.0005, "method": "semi_implicit_euler"})
    stiff = [r for r in a["ground_margins"] if r["ground"] == "stiff"]
    assert len(stiff) == 3 and len(a["ground_margins"]) == 6
    ndob = [r for r in stiff if r["controller"] == "NDOB"][0]
    assert abs(ndob["backward"] - t[(t.ground == "mujoco-0.002") & (t.controller == "NDOB")].backward.iloc[0]) < 0.5
    with pytest.raises(hz.Error, match="ground 'mujuco': not a built-in ground"):
        hz.push_tolerance("rabbit", ground="mujuco")
    with pytest.raises(hz.Error, match=r"ground\[0\]: unknown field `solrf`"):
        hz.push_tolerance("rabbit", ground={"contact": {"law": "mujoco", "solrf": 1}})
    with pytest.raises(hz.Error, match="eps_c: "):
        hz.push_tolerance("rabbit", ground="mujoco", eps_c=1e-4)
    with pytest.raises(hz.Error, match="tol must be positive"):
        hz.push_tolerance("rabbit", ground="mujoco", tol=0.0)


def test_push_tolerance_on_a_grid_is_the_clis_and_bad_spacings_are_errors(tmp_path):
    # Every push of a 0.5 N grid, each way: the same first falls and last walks as
    # `push-tolerance --grid`; on the rigid model the bisected edge lies between them.
    out = tmp_path / "tol.json"
    cli("push-tolerance", "--gaits", "rabbit", "--eps-c", "0.1", "--max", "12", "--grid", "0.5",
        "--out", out)
    want = json.loads(out.read_text())["tables"][0]["rows"]
    t = hz.push_tolerance("rabbit", eps_c=0.1, max=12, grid=0.5)
    assert len(t) == len(want) == 3
    for r, (_, row) in zip(want, t.iterrows()):
        for side in ("backward", "forward"):
            g = r[f"{side}_grid"]
            first, last = row[f"{side}_first_fall"], row[f"{side}_last_walk"]
            assert (first if g["first_fall"] is not None else None) == g["first_fall"]
            assert last == g["last_walk"]
            assert row[f"{side}_walks_above_first_fall"] == g["walks_above_first_fall"]
            if g["first_fall"] is not None:
                assert last <= row[side] < first, (side, row)
    assert "backward_first_fall" not in hz.push_tolerance("three-link", eps_c=0.1, max=5).columns
    for bad in (0.0, float("nan"), 1e-3):
        with pytest.raises(hz.Error, match="grid"):
            hz.push_tolerance("rabbit", eps_c=0.1, max=12, grid=bad)


def test_a_gait_designed_for_a_contrast_from_python_has_it_on_its_grid():
    # Issue 33, item 3, from Python: the scan of `gait design --ground mujoco --contrast -10`
    # at ε_c = 0.12 (one candidate here), its grid every 0.1 N; the gait records the ε_c.
    g = hz.Gait.design("rabbit", speed=1.12, degree=4, eps_c=0.12, ground="mujoco",
                       contrast=-10, contrast_reach=0, contrast_grid=0.1)
    c = g.design_info["contrast"]
    assert c["met"] and len(c["candidates"]) == 1, c
    k = c["candidates"][c["chosen"]]
    assert k["ndob_margin"] >= 12 and k["nominal_margin"] <= 8 and k["exceptions"] == [], k
    assert g.contrast_eps_c == 0.12 and "contrast_grid = 0.1" in g.text
    with pytest.raises(hz.Error, match=r"contrast_grid 0: it must be in \[0.01, 2\] N"):
        hz.Gait.design("rabbit", speed=1.12, ground="mujoco", contrast=-10, contrast_grid=0)


def test_the_benchmark_is_the_clis_and_bad_settings_are_errors(tmp_path):
    """The observers' benchmark from Python: the same rows and tuning as `hzd-ndob benchmark`."""
    b = hz.benchmark("rabbit", eps_grid=[0.05, 0.2], ground=None, random_runs=1, tol=1.0,
                     calls=200)
    cli("benchmark", "--eps-grid", "0.05,0.2", "--ground", "none", "--random-runs", "1",
        "--tol", "1", "--calls", "200", "--out", tmp_path / "b")
    want = json.loads((tmp_path / "b" / "benchmark.json").read_text())
    assert len(b["rows"]) == len(want["rows"]) == 7 * 12
    for got, w in zip(b["rows"].to_dict("records"), want["rows"]):
        assert (got["case"], got["controller"], got["tuning"]) == (w["case"], w["controller"], w["tuning"])
        assert got["survival"] == w["survival"]
        assert got["rms_output"] == pytest.approx(w["rms_output"], rel=1e-12)
    assert list(b["tuning"]["backward"]) == [p["backward"] for p in want["tuning"]]
    assert set(b["best_eps"]) == {"hybrid", "momentum", "eso", "kalman", "ekf"}
    assert list(b["cost"]["controller"]) == ["none", "hybrid", "momentum", "eso", "kalman", "ekf"]
    with pytest.raises(hz.Error, match="mujuco"):
        hz.benchmark(ground="mujuco")
    with pytest.raises(hz.Error, match="eps"):
        hz.benchmark(eps=float("nan"))


def test_iss_study_is_the_clis_and_bad_families_are_errors(tmp_path):
    """Theorem 1's gain study from Python: the same rows and gains as `hzd-ndob iss-study`."""
    s = hz.iss_study("rabbit", families=["sinusoid-2", "constant-backward"],
                     amplitudes=np.array([0.5, 1.0]), duration=8)
    cli("iss-study", "--families", "sinusoid-2,constant-backward", "--amplitudes", "0.5,1",
        "--duration", "8", "--out", tmp_path / "iss")
    want = json.loads((tmp_path / "iss" / "iss-study.json").read_text())
    assert len(s["rows"]) == 28 and len(s["gains"]) == 14
    for got, w in zip(s["rows"].to_dict("records"), want["rows"]):
        assert got["family"] == w["family"] and got["controller"] == w["controller"]
        assert got["bound_state"] == pytest.approx(w["bound_state"], rel=1e-12)
    assert list(s["gains"]["slope"]) == pytest.approx([g["slope"] for g in want["gains"]], rel=1e-12)
    assert s["fixed_point"].shape == (10,)
    assert s["clock_orbit"] == want["clock_orbit"]
    assert list(s["rows"]["d_tangential"]) == pytest.approx([r["d_tangential"] for r in want["rows"]], rel=1e-12)
    with pytest.raises(hz.Error, match="'wobble' is not a family"):
        hz.iss_study(families=["wobble"])
    with pytest.raises(hz.Error, match="ascend"):
        hz.iss_study(families="sinusoid-1", amplitudes=[2, 1])
    with pytest.raises(hz.Error, match="eps"):
        hz.iss_study(families="sinusoid-1", eps=float("nan"))
