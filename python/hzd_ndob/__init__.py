"""hzd-ndob from Python: planar bipeds under hybrid-zero-dynamics control with the hybrid
nonlinear disturbance observer, computed by the project's Rust core.

    import hzd_ndob as hz
    m = hz.Model("rabbit")                       # a built-in name, or a description/URDF path
    d = m.dynamics(q, qd)                        # the keys of `hzd-ndob model dynamics --json`
    qdd = m.forward_dynamics(q, qd, u)
    r = hz.run("examples/scenarios/paper-ndob-push.toml")
    r.summary, r.timeseries, r.impacts          # dict, pandas.DataFrame, pandas.DataFrame
    t = hz.Sweep("examples/sweeps/push-magnitude-duration.toml").run()          # runs.csv
    t = hz.Sweep(path).run(client=dask.distributed.Client(...))               # on Dask

Every number is the CLI's: the same Rust functions compute it, and what the CLI writes as
JSON or CSV reaches Python as that text. Errors raise `hz.Error` (a `ValueError`) with the
CLI's one-line message.
"""

from __future__ import annotations

import csv
import io
import json
import os
import warnings
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
import pandas as pd

from . import _core
from ._core import Error

__all__ = ["Error", "Model", "Gait", "Scenario", "Run", "run", "Sweep", "reproduce", "Controller", "FloatingMap", "benchmark",
           "pinned_from_floating", "floating_from_pinned", "floating_walk", "push_tolerance", "iss_study"]

# The arrays in `dynamics` and `impact` results.
_ARRAYS = {"q", "qd", "M", "h", "G", "B", "com", "qd_post", "impulse", "q_plus", "qd_plus",
           "old_stance_foot_velocity"}


_F64 = np.dtype(np.float64)
_ND = np.ndarray


def _vector(name: str, x: Any, n: int) -> np.ndarray:
    """`x` as a float64 vector of length `n`, or `Error` naming the argument."""
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise Error(f"{name}: expected {n} numbers, got {x!r} ({e})") from None
    if a.shape != (n,):
        raise Error(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise Error(f"{name}: every entry must be a finite number, got {a.tolist()}")
    return a


def _plain(name: str, v: Any) -> Any:
    """An option or scenario value as plain Python (numpy scalars and arrays as numbers and
    lists), or `Error` naming it: NaN and infinities are refused, as are types no file can
    hold."""
    if isinstance(v, np.generic):
        v = v.item()
    elif isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        if not np.isfinite(v):
            raise Error(f"{name}: {v} is not a finite number")
        return v
    if isinstance(v, (list, tuple)):
        return [_plain(f"{name}[{i}]", x) for i, x in enumerate(v)]
    if isinstance(v, dict):
        return {_key(name, k): _plain(f"{name}.{k}", x) for k, x in v.items()}
    raise Error(f"{name}: a value must be a number, string, bool, list or table, got {v!r}")


def _key(name: str, k: Any) -> str:
    if not isinstance(k, str):
        raise Error(f"{name}: a key must be a string, got {k!r}")
    return k


def _options(what: str, options: Dict[str, Any]) -> str:
    """Keyword options as the JSON text the core reads (checked by `_plain`)."""
    return json.dumps({k: _plain(f"{what} option {k}", v) for k, v in options.items()},
                      allow_nan=False)


def _matrix(name: str, x: Any, cols: int, rows: Optional[int] = None) -> np.ndarray:
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise Error(f"{name}: expected an (n, {cols}) array of numbers ({e})") from None
    if a.ndim != 2 or a.shape[1] != cols or (rows is not None and a.shape[0] != rows):
        want = f"({rows if rows is not None else 'n'}, {cols})"
        raise Error(f"{name}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise Error(f"{name}: every entry must be a finite number")
    return a


def _arrays(d: Dict[str, Any]) -> Dict[str, Any]:
    out = {}
    for k, v in d.items():
        if k in _ARRAYS:
            out[k] = np.asarray(v, dtype=np.float64)
        elif k == "swing_foot":
            out[k] = {"p": np.asarray(v["p"]), "J": np.asarray(v["J"])}
        elif k == "frames":
            out[k] = {f: np.asarray(p) for f, p in v.items()}
        else:
            out[k] = v
    return out


class Model:
    """A robot model: a built-in name (`rabbit`, `three-link`) or the path of a biped
    description (`.toml`) or URDF."""

    def __init__(self, name_or_path: str):
        self._source = os.fspath(name_or_path)
        self._m = _core.Model(self._source)

    @property
    def name(self) -> str:
        """The model's name."""
        return self._m.name

    @property
    def joints(self) -> List[str]:
        """The joints in coordinate order (the first is the stance-foot pivot)."""
        return self._m.joints

    @property
    def nq(self) -> int:
        """The number of joints N (N − 1 are actuated)."""
        return self._m.nq

    def dynamics(self, q: Sequence[float], qd: Sequence[float]) -> Dict[str, Any]:
        """`hzd-ndob model dynamics --json` at (q, q̇): joints, M, h, G, B, frames,
        swing_foot {p, J}, kinetic_energy, potential_energy, com; matrices and vectors as
        numpy arrays."""
        n = self.nq
        text = self._m.dynamics_json(_vector("q", q, n).tolist(), _vector("qd", qd, n).tolist())
        return _arrays(json.loads(text))

    def impact(self, q: Sequence[float], qd: Sequence[float]) -> Dict[str, Any]:
        """`hzd-ndob model impact --json` for the impact at (q⁻, q̇⁻): qd_post, impulse,
        friction_ratio, old_stance_foot_velocity, q_plus, qd_plus, problems."""
        n = self.nq
        text = self._m.impact_json(_vector("q", q, n).tolist(), _vector("qd", qd, n).tolist())
        return _arrays(json.loads(text))

    def mjcf(self, foot_radius: float = 0.005, timestep: float = 0.0005,
             solref=(0.002, 1.0)) -> str:
        """The model as MuJoCo MJCF text: the same tree rooted at the first leg's foot on a
        planar floating base (qpos = [x, z, q], q the model's coordinates, fixed labelling),
        point-like sphere feet, a motor on each actuated joint (docs/runtime.md)."""
        return self._m.mjcf(float(foot_radius), float(timestep),
                            (float(solref[0]), float(solref[1])))

    def forward_dynamics(self, q, qd, u) -> np.ndarray:
        """q̈ from `M(q) q̈ + h(q, q̇) = B u` (u: the N − 1 actuated torques)."""
        try:
            # float64 vectors go straight to Rust, which checks their lengths and values.
            return self._m.forward_dynamics(q, qd, u)
        except TypeError:
            n = self.nq
            return self._m.forward_dynamics(_vector("q", q, n), _vector("qd", qd, n),
                                            _vector("u", u, n - 1))

    def forward_dynamics_batch(self, Q, QD, U) -> np.ndarray:
        """`forward_dynamics` for every row: Q, QD of shape (n, N), U of shape (n, N − 1);
        returns (n, N)."""
        n = self.nq
        Q = _matrix("Q", Q, n)
        return self._m.forward_dynamics_batch(Q, _matrix("QD", QD, n, Q.shape[0]),
                                              _matrix("U", U, n - 1, Q.shape[0]))

    def __repr__(self) -> str:
        return f"hz.Model({self.name!r}: {self.nq} joints)"


class Gait:
    """A gait (Bézier virtual constraints, hybrid invariant): a built-in name (`rabbit`,
    `rabbit-efficient`, `rabbit-mujoco`, `rabbit-mujoco-strict`, `rabbit-mujoco-stiff`, `three-link`), a gait file, or a design. It knows its model (the one
    its file records) unless given `model`."""

    def __init__(self, text: str, path: str, model: Optional[str] = None):
        self.text, self.path = text, path
        self.model = model if model is not None else _core.gait_model(text, path)
        """The model it is for: a built-in name or a description/URDF path."""
        self.design_info: Optional[Dict[str, Any]] = None
        """For a designed gait: metrics, violations, the optimiser's status, evaluations."""

    @classmethod
    def read(cls, name_or_path, model: Optional[str] = None) -> "Gait":
        """A built-in gait or a gait file."""
        text, path = _core.gait_text(os.fspath(name_or_path))
        return cls(text, path, model)

    @classmethod
    def design(cls, model, speed: float = 0.75, **options) -> "Gait":
        """Design a gait as `hzd-ndob gait design` does, for `model` (a `Model`, or its name or
        path) at `speed` m/s. Options: sustained_push ((backward, forward) N: the orbit exists
        and the ground carries it at both ends), min_sustained_push (F: the same as
        sustained_push = (-F, 0)), degree, start (a gait name or file; default: the first gait
        from the model's geometry), mid_clearance, require_clearance, knee_margin,
        friction_fraction, min_normal_fraction, max_evaluations, eps_c (s, default 0.1: the
        controller time constant at which the result's closed loop is checked). Raises `Error`
        if the result violates a constraint; `design_info["closed_loop"]` says whether the
        closed loop is stable at eps_c (spectral radius, and the stable range of ε_c when it
        is not), and a `UserWarning` is issued when it is not.

        With `ground` (as `push_tolerance`'s, one) and `contrast` (a push in N, negative:
        backward), `gait design --ground G --contrast F`: a scan of designs over `speeds` (a
        list, default `[speed]`) and the sustained backward push they carry (from |F| by
        `contrast_step` N up to |F| + `contrast_reach`), each judged by its push margins on the
        ground; the gait kept is the most robust contrast (the NDOB survives |F| +
        `contrast_margin`, default 2 N, the nominal controller not |F| − it; a design whose
        bisected margins meet that is checked on a grid every `contrast_grid` N, default
        0.25, within the margins).
        `design_info["contrast"]` holds the scan (`candidates`, with `pareto`), `met` and
        `chosen`; a `UserWarning` says when no gait meets both margins."""
        source = model._source if isinstance(model, Model) else os.fspath(model)
        text, info = _core.gait_design(source, _options("gait design", dict(speed=speed, **options)))
        g = cls(text, "<designed>", source)
        g.design_info = json.loads(info)
        if g.design_info["violations"]:
            raise Error("the design is not feasible: " + "; ".join(g.design_info["violations"]))
        con = g.design_info.get("contrast")
        if con is not None and not con["met"]:
            k = con["candidates"][con["chosen"]]
            warnings.warn(
                f"no gait of the contrast scan meets both margins on {con['ground']}: the closest"
                f" kept has the NDOB at {k['ndob_margin']:.2f} N and the nominal controller at"
                f" {k['nominal_margin']:.2f} N ({k['slack']:+.2f} N short)", stacklevel=2)
        cl = g.design_info.get("closed_loop")
        if cl is not None and not cl["stable"]:
            below = cl["stable_eps_c_below"]
            warnings.warn(
                f"the designed gait's closed loop is unstable at eps_c = {cl['eps_c']} s"
                f" (spectral radius {cl['spectral_radius']})"
                + (f"; it is stable for eps_c up to {below:.4f} s" if below is not None else ""),
                stacklevel=2,
            )
        return g

    def analyze(self, eps_c: float = 0.1, poincare: bool = True, ground=None,
                eps: float = 0.1, jump: str = "paper") -> Dict[str, Any]:
        """`hzd-ndob gait analyze --json`: invariance, zero dynamics, orbit, metrics, Poincaré
        eigenvalues (full order at `eps_c` when `poincare`), sustained-push limits,
        violations. With `poincare`, also `observer_stability`: Proposition 6 numerically,
        the extended map of the robot and the hybrid NDOB (observer `eps`, its `jump` map) —
        its spectral radius, the estimate's block and the stable range of ε (`eps_range`).
        With `ground` (as `push_tolerance`'s), also `ground_margins`: the push margins at
        `eps_c` on the rigid model and each ground, as `push_tolerance`'s rows (a list of
        dicts)."""
        r = json.loads(_core.gait_analyze(self.text, self.path, self.model, float(eps_c),
                                          bool(poincare), float(eps), str(jump)))
        if ground is not None:
            t = push_tolerance(self, ground=ground, eps_c=eps_c)
            r["ground_margins"] = t.to_dict("records")
        return r

    @property
    def contrast_eps_c(self) -> float:
        """The controller time constant ε_c (s) at which the gait's contrast was designed
        (`gait design --ground … --contrast … --eps-c`, recorded as `contrast_eps_c` in its
        `[design]` table), or 0.1, the paper's, for a gait without one: run it there."""
        import re
        m = re.search(r"^contrast_eps_c\s*=\s*(\S+)\s*$", self.text, re.M)
        return float(m.group(1)) if m else 0.1

    def write(self, path) -> None:
        """Write the gait file; it records its model relative to `path`."""
        path = os.fspath(path)
        text = _core.gait_for_file(self.text, self.path, self.model, path)
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)

    def __repr__(self) -> str:
        return f"hz.Gait({self.path!r} for {self.model!r})"


def _units(columns) -> Dict[str, str]:
    """The units of CSV columns, as the CLI's `.units.json` sidecars give them."""
    return dict(_core.column_units([str(c) for c in columns]))


class Run:
    """A simulated scenario: what `hzd-ndob run` writes."""

    def __init__(self, out: "_core.RunOutput"):
        self.summary: Dict[str, Any] = json.loads(out.summary_json)
        """The content of summary.json."""
        self.timeseries: pd.DataFrame = pd.read_csv(io.StringIO(out.timeseries_csv))
        """timeseries.csv (its units: `units`)."""
        self.impacts: pd.DataFrame = pd.read_csv(io.StringIO(out.impacts_csv))
        """impacts.csv, one row per impact."""
        self.units: Dict[str, str] = _units(list(self.timeseries.columns) + list(self.impacts.columns))
        """The unit of every column of `timeseries` and `impacts`."""

    @property
    def fell(self) -> bool:
        """Whether the robot fell (stopped walking, slipped, …) before the end."""
        return bool(self.summary["run"]["fell"])

    def __repr__(self) -> str:
        r = self.summary["run"]
        how = f"fell at {r['fall_time']:.4f} s: {r['fall_reason']}" if r["fell"] else "walked to the end"
        return f"hz.Run({self.summary['scenario']!r}: {r['steps']} steps, {how})"


def _toml_str(s: str) -> str:
    """`s` as a TOML basic string: any Unicode, with the quote, the backslash and the control
    characters TOML forbids escaped (JSON's escapes are not all TOML's: non-BMP characters)."""
    out = ['"']
    for ch in s:
        c = ord(ch)
        if 0xD800 <= c <= 0xDFFF:
            raise Error(f"{s!r} holds a lone surrogate (not Unicode text)")
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif c < 0x20 or c == 0x7F:
            out.append(f"\\u{c:04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_str(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise Error(f"a scenario value must be a number, string, bool, list or table, got {v!r}")


def _toml(d: Dict[str, Any]) -> str:
    """A scenario dict as TOML (tables and arrays of tables as sections; every key quoted, so a
    key is only ever a key). Values go through `_plain` first (numpy scalars, NaN refused)."""
    d = _plain("scenario", d)
    lines, tables = [], []
    for k, v in d.items():
        if v is None:
            raise Error(f"scenario.{k}: None is not a value (leave the key out)")
        if isinstance(v, dict):
            tables.append((k, v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables.append((k, v, True))
        else:
            lines.append(f"{_toml_str(k)} = {_toml_value(v)}")
    for k, v, many in tables:
        for t in (v if many else [v]):
            lines.append(f"\n[[{_toml_str(k)}]]" if many else f"\n[{_toml_str(k)}]")
            for kk, vv in t.items():
                if vv is None:
                    raise Error(f"scenario.{k}.{kk}: None is not a value (leave the key out)")
                lines.append(f"{_toml_str(kk)} = {_toml_value(vv)}")
    return "\n".join(lines) + "\n"


class Scenario:
    """A scenario (docs/scenarios.md), checked completely when made."""

    def __init__(self, text: str, path: str = "<python>.toml"):
        self.text, self.path = text, path
        self.name = _core.check_scenario(text, path)

    @classmethod
    def read(cls, path) -> "Scenario":
        """A scenario file."""
        path = os.fspath(path)
        try:
            with open(path, encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            raise Error(f"{path}: {e.strerror}") from None
        return cls(text, path)

    @classmethod
    def from_dict(cls, d: Dict[str, Any], path: str = "<python>.toml") -> "Scenario":
        """A scenario from a dict with the file's tables (`{"gait": {"file": "rabbit"}, …}`);
        relative paths are taken from the current directory (or `path`'s)."""
        return cls(_toml(d), path)

    def run(self) -> Run:
        """Simulate it (without the GIL): a `Run`."""
        return Run(_core.run_scenario_text(self.text, self.path))


def run(path) -> Run:
    """Run a scenario file: `Run` with `summary` (dict, summary.json), `timeseries` and
    `impacts` (pandas.DataFrame, the CSV files of `hzd-ndob run`) and `units`."""
    return Scenario.read(path).run()


def reproduce(out="out/reproduce", gait: str = "rabbit", push: float = -10.0, eps: float = 0.1,
              eps_c: float = 0.1, jump: str = "paper", integrator: str = "auto") -> Dict[str, Any]:
    """The paper's experiment (Section VI), as `hzd-ndob reproduce` runs it: RABBIT on `gait`
    (a built-in name or a gait file), the trapezoid hip push of `push` N (2→3 s, held to 6 s,
    0 at 7 s), nominal and NDOB control (observer `eps`, controller `eps_c` s, the observer's
    `jump` map: paper, continuous or force_reestimate; `integrator`: auto, dopri5 or ark548).

    Writes into `out` what the CLI writes (the four runs' CSVs: nominal_no_push, nominal_push,
    ndob_push, ndob_no_push and their _impacts; fig5 and fig6 as PNG and SVG; animation.html;
    summary.json) and returns summary.json as a dict: `runs` (each run's statistics over the
    push window), `identities` (the paper's jump identities on the NDOB runs), `jump_maps`,
    `settings`, `nu2`, `compute_seconds`. Runs without the GIL."""
    text = _core.reproduce(os.fspath(out), os.fspath(gait), float(push), float(eps),
                           float(eps_c), str(jump), str(integrator))
    return json.loads(text)


class _Progress:
    """A progress bar over `total` runs on stderr: tqdm's if it is installed, else one line."""

    def __init__(self, total: int, what: str):
        self.total, self.done, self.what = total, 0, what
        try:
            from tqdm.auto import tqdm
            self.bar = tqdm(total=total, desc=what, unit="run")
        except ImportError:
            self.bar = None
            self._draw()

    def _draw(self):
        import sys
        width = 30
        k = width * self.done // max(1, self.total)
        sys.stderr.write(f"\r{self.what} [{'#' * k}{' ' * (width - k)}] {self.done}/{self.total} runs")
        sys.stderr.flush()

    def update(self, n: int):
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        else:
            self._draw()

    def close(self):
        if self.bar is not None:
            self.bar.close()
        else:
            import sys
            sys.stderr.write("\n")


def _table(columns: List[str], rows: List[List[str]]) -> pd.DataFrame:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows(rows)
    buf.seek(0)
    return pd.read_csv(buf)


def _shard_rows(path: str, start: int, end: int) -> List[List[str]]:
    """One Dask task: rows start..end of the sweep (one thread: the worker is the unit)."""
    from hzd_ndob import _core as core
    return core.sweep_rows(path, start, end, 1)


class Sweep:
    """A sweep file (docs/sweeps.md): a scenario over grids or random draws of its fields."""

    def __init__(self, path):
        self.path = os.path.abspath(os.fspath(path))
        self.columns, self.runs = _core.sweep_plan(self.path)

    def __len__(self) -> int:
        return self.runs

    def run(self, client=None, shards: Optional[int] = None, threads: int = 0,
            progress: bool = False) -> pd.DataFrame:
        """The sweep's table — what `hzd-ndob sweep` writes as runs.csv — as a DataFrame, in run
        order. With a `dask.distributed.Client`, the runs are split into `shards` tasks (default:
        4 per worker) computed on its workers and gathered in order: the same table. Without,
        on `threads` threads here (0: all cores). `progress=True` shows a bar on stderr (tqdm's
        if installed) as shards (here: chunks of runs) finish; the table is the same."""
        if client is None:
            if not progress:
                return _table(self.columns, _core.sweep_rows(self.path, 0, self.runs, threads))
            chunks = max(1, min(self.runs, 50))
            bounds = [self.runs * k // chunks for k in range(chunks + 1)]
            bar, rows = _Progress(self.runs, os.path.basename(self.path)), []
            try:
                for a, b in zip(bounds[:-1], bounds[1:]):
                    if b > a:
                        rows.extend(_core.sweep_rows(self.path, a, b, threads))
                        bar.update(b - a)
            finally:
                bar.close()
            return _table(self.columns, rows)
        if shards is None:
            workers = max(1, len(client.scheduler_info().get("workers", {})))
            shards = 4 * workers
        shards = max(1, min(shards, self.runs))
        bounds = [self.runs * k // shards for k in range(shards + 1)]
        spans = [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        futures = [client.submit(_shard_rows, self.path, a, b, pure=False) for a, b in spans]
        try:
            if progress:
                from dask.distributed import as_completed
                bar = _Progress(self.runs, os.path.basename(self.path))
                size = {f.key: b - a for f, (a, b) in zip(futures, spans)}
                try:
                    for f in as_completed(futures):
                        bar.update(size[f.key])
                finally:
                    bar.close()
            parts = client.gather(futures)
        except Exception as e:  # a worker failed: nothing half-merged is returned
            raise Error(f"the sweep {self.path} failed on a Dask worker: {e}") from e
        rows = [r for part in parts for r in part]
        if len(rows) != self.runs:
            raise Error(f"the Dask workers returned {len(rows)} rows for {self.runs} runs")
        return _table(self.columns, rows)


class Controller(_core.Controller):
    """The HZD controller and the hybrid NDOB as a component for your own loop (MuJoCo, a
    robot): `u = c.step(t, q, qd, touchdown=...)` every control period returns the N − 1
    motor torques. `q`, `qd` are in the fixed labelling (the model's coordinates with the first
    leg in stance, whichever leg is in stance now; from a floating base:
    `pinned_from_floating`). Options (all optional; a wrong key is an `Error`): eps_c (0.1),
    saturate (True, the default: the model's limits; a number: ± that many N·m; False), observer ("hybrid" | "standard" | "momentum" | "eso" | "kalman" | "ekf" | "none" |
    "ideal", the names scenario files take for observer.kind, with each observer's own keys as
    options), eps (0.1), jump ("paper" | "continuous" | "force_reestimate" |
    "paper_predicted"),
    discretization ("exact" | "backward_euler" | "euler"), impact ("hold", the default: the
    estimate held through a compliant impact | "jump": the paper's map, for rigid impacts),
    hold_max_time (0.03 s), hold_foot_speed (0.05 m/s), hold_unload_force (1 N), switch
    ("signal" | "foot_height"), switch_height (0 m), switch_min_phase (0.5), initial_stance
    ("first" | "second"). A torque computed beyond 100 × the model's limit (before
    saturation) raises `Error`, naming the joint. See docs/runtime.md."""

    def __new__(cls, model="rabbit", gait="rabbit", **options):
        source = model._source if isinstance(model, Model) else os.fspath(model)
        if isinstance(gait, Gait):
            builtin = "<built-in>/models/gaits/"
            if gait.path.startswith(builtin):
                g = gait.path[len(builtin):-len(".toml")]
            elif gait.path.startswith("<"):
                raise Error("Controller: write a designed gait to a file first (Gait.write)")
            else:
                g = gait.path
        else:
            g = os.fspath(gait)
        return super().__new__(cls, source, g, _options("Controller", options))

    # step(t, q, qd, touchdown=False, foot_speed=None, normal_force=None) is the extension's
    # own method (no Python frame on the hot path): the N − 1 torques; `touchdown`: the swing
    # foot has just touched down; `foot_speed`, `normal_force`: (first, second) leg, for the
    # hold rule.

    @property
    def status(self) -> Dict[str, Any]:
        """What the last call did: stance, switched, holding, theta, s, dhat (N), y (N − 1)."""
        stance, switched, holding, theta, s, dhat, y = self.status_tuple()
        return dict(stance=stance, switched=switched, holding=holding, theta=theta, s=s,
                    dhat=np.array(dhat), y=np.array(y))

    def reset(self, stance: str = "first") -> None:
        """Start afresh (d̂ = 0) with `stance` in stance."""
        super().reset(stance)


def floating_walk(model="rabbit", gait="rabbit", *, ground=None, duration: float = 15.0,
                  push: float = 0.0, start=None, **options) -> Dict[str, Any]:
    """RABBIT (or `model`) on real ground inside hzd-ndob: the floating plant (base x, z and
    pitch plus the joints, both feet on the ground) driven by the controller component as a
    robot's computer drives a robot, under the paper's trapezoid of `push` N at the hip
    (0 → push over 2–3 s, held to 6 s, 0 at 7 s).

    `ground` (dict; all optional): `contact` — `{"law": "mujoco", "solref": [0.02, 1],
    "solimp": [0.9, 0.95, 0.001, 0.5, 2], "mu": <model's>, "foot_radius": 0.005}` (MuJoCo's soft
    contact, MuJoCo's defaults), `{"law": "compliant", "stiffness", "exponent", "damping",
    "mu", "bristle_stiffness", "bristle_damping", "viscous"}` or `{"law": "rigid", "mu"}` (rigid
    ground with Coulomb friction: stick, slip, lift-off and impacts, located); `dt` (0.5 ms for
    mujoco, 0.1 ms for compliant, 1 ms for rigid), `control_period` (every step), `method`
    ("rk4" | "semi_implicit_euler", MuJoCo's; rigid: rk4 only). `start`: (q, qd) in the fixed
    labelling, default the orbit's start. `options`: the `Controller`'s, with `impact="hold"` by
    default on the soft and compliant contacts (a compliant impact lasts milliseconds: an
    observer not held through it absorbs it) and the paper's `impact="jump"` on rigid ground
    (its impact is instantaneous). Returns dict: fell, time, why, steps, distance, speed,
    max_depth, slip_time (how long a loaded foot slid, s), start, step_time, compute_seconds.
    See docs/theory.md and docs/runtime.md."""
    law = ((ground or {}).get("contact") or {}).get("law") if isinstance(ground, dict) else None
    options.setdefault("impact", "jump" if law == "rigid" else "hold")
    source = model._source if isinstance(model, Model) else os.fspath(model)
    g = gait.path if isinstance(gait, Gait) else os.fspath(gait)
    gj = json.dumps(_plain("ground", ground or {}), allow_nan=False)
    q0 = qd0 = None
    if start is not None:
        q0, qd0 = (list(map(float, np.asarray(x, dtype=float))) for x in start)
    out = _core.floating_walk(source, g, _options("floating_walk", options), gj,
                              float(duration), float(push), q0, qd0)
    return json.loads(out)


def _ground_list(ground) -> List[Any]:
    if ground is None:
        return []
    if isinstance(ground, (str, os.PathLike, dict)):
        ground = [ground]
    return [_plain("ground", g) if isinstance(g, dict) else os.fspath(g) for g in ground]


def _kind(ending) -> Optional[str]:
    return None if ending is None else ending["kind"]


def iss_study(gait="rabbit", *, model=None, families=None, amplitudes=None,
              duration: float = 20.0, eps: float = 0.1, eps_c: float = 0.1) -> Dict[str, Any]:
    """`hzd-ndob iss-study`: Theorem 1 numerically. For each push family and amplitude (N) and
    each controller (nominal, NDOB, momentum, ESO, Kalman, EKF on a 1 kHz clock, all at `eps`;
    ideal), a `duration` s run from the orbit; its ultimate bound is the largest
    `‖[q⁺; q̇⁺] − x*‖₂` (the EKF's from its clocked loop's own orbit; and, for the observers that
    estimate d, `‖d̂⁺ − d⁺‖∞`) at the impacts
    of the second half. `families`: words as the CLI's ("constant-backward",
    "constant-forward", "sinusoid-<f Hz>", "random-<seed>"); `None`: the CLI's defaults, as
    for `amplitudes`. Returns `rows` (a DataFrame: family, amplitude, controller, fell,
    fall_time, bound_state, bound_estimate, d_tangential, d_rate, d_jump), `gains` (a
    DataFrame: family, controller, slope, slope_tangential, linear_up_to, survives_up_to),
    `fixed_point` (x*, numpy), `clock_orbit` (the EKF loop's: rate, state, offset, spread; None if it does not walk
    unpushed) and
    `settings`."""
    import tempfile
    if isinstance(families, str):
        families = [families]
    fam = [] if families is None else [str(f) for f in families]
    amps = [] if amplitudes is None else [float(a) for a in np.atleast_1d(amplitudes)]
    src = "" if model is None else (model._source if isinstance(model, Model) else os.fspath(model))
    with tempfile.TemporaryDirectory(prefix="hzd-ndob-iss-") as tmp:
        path, src = _gait_file(gait, src, tmp)
        out = json.loads(_core.iss_study(path, src, fam, amps, float(duration), float(eps),
                                         float(eps_c)))
    return dict(rows=pd.DataFrame(out["rows"]), gains=pd.DataFrame(out["gains"]),
                fixed_point=np.array(out["fixed_point"]), clock_orbit=out["clock_orbit"],
                settings=out["settings"])


def _gait_file(gait, src, tmp):
    """A gait (a `Gait`, a built-in name or a path) as a path the native side reads, written
    into `tmp` if the `Gait` has no file, and the model source (`src`, or the `Gait`'s)."""
    if not isinstance(gait, Gait):
        return os.fspath(gait), src
    if os.path.isfile(gait.path):
        return gait.path, src or gait.model
    path = os.path.join(tmp, "gait.toml")
    gait.write(path)
    return path, src or gait.model


def benchmark(gait="rabbit", *, model=None, eps: float = 0.1, eps_grid=None,
              ground="mujoco-0.005", random_runs: int = 8, random_amplitude: float = 10.0,
              tol: float = 0.25, max: float = 40.0, calls: int = 20000) -> Dict[str, Any]:
    """`hzd-ndob benchmark`: every observer (the hybrid NDOB "hybrid", the generalized-momentum
    observer "momentum", the extended-state observer "eso", the Kalman filter "kalman", the
    extended Kalman filter "ekf", on a 1 kHz clock) beside the nominal controller
    ("none") and the ideal compensation ("ideal"), on the cases of the CLI — the paper's push,
    the links ±20 % heavier than the controller's model, sensor noise, quantisation and a
    1 ms delay on a 1 kHz clock, `random_runs` seeded random push trains of
    `random_amplitude` N, and the floating plant on `ground` (None: no such case) — at the
    common `eps` and at each observer's best ε of `eps_grid` (by backward push tolerance,
    bisected to `tol` N up to `max` N). Returns `rows` (a DataFrame: case, controller,
    tuning, eps, runs, survival, steps, rms_output, rms_ed, rms_compensation_error,
    peak_torque, torque_noise), `tuning` (a DataFrame: controller, eps, backward, forward),
    `best_eps` (a dict), `cost` (a DataFrame: controller, micros_per_call) and `settings`."""
    import tempfile
    grid = [] if eps_grid is None else [float(e) for e in np.atleast_1d(eps_grid)]
    src = "" if model is None else (model._source if isinstance(model, Model) else os.fspath(model))
    with tempfile.TemporaryDirectory(prefix="hzd-ndob-benchmark-") as tmp:
        path, src = _gait_file(gait, src, tmp)
        out = json.loads(_core.benchmark(path, src, float(eps), grid,
                                         None if ground is None else str(ground),
                                         int(random_runs), float(random_amplitude), float(tol),
                                         float(max), int(calls)))
    return dict(rows=pd.DataFrame(out["rows"]), tuning=pd.DataFrame(out["tuning"]),
                best_eps=dict(out["best_eps"]), cost=pd.DataFrame(out["cost"]),
                settings=out["settings"])


def push_tolerance(gaits="rabbit", *, model=None, ground=None, eps_c=0.1, tol: float = 0.1,
                   max: float = 60.0, grid=None) -> pd.DataFrame:
    """`hzd-ndob push-tolerance --ground …`: the largest paper-shaped hip push (the trapezoid,
    2→3 s, held to 6 s, 0 at 7 s; 15 s runs) each controller survives — nominal, NDOB (ε = 0.1,
    the paper's jump map on the rigid model, the hold rule on compliant contact) and ideal
    compensation — backward and forward, bisected to `tol` N up to `max` N, on the rigid
    model and on each ground of `ground`, with the gait's unpushed walk there.

    `gaits`: a gait (built-in name, file, or `Gait`) or a list of them. `ground`: a name
    ("rigid"; "mujoco": MuJoCo's default contact, solref 0.02 s; "mujoco-<τ>", e.g.
    "mujoco-0.005", run as MuJoCo runs the project's MJCF: semi-implicit Euler at 0.5 ms),
    a TOML file with a scenario's [plant] table, a dict of that table (`kind` "floating"
    unless given, an optional `name`), or a list of them; the rigid model is always the first.
    On a floating ground the torques are saturated at the model's limits. `eps_c`: a number or
    a list. Returns one row per gait, ground, ε_c and controller: backward, forward (N),
    backward_ended_by, forward_ended_by (the fall rule of the weakest push not survived),
    runs, walks_unpushed, speed (m/s) and step_time (s) of the unpushed walk (nominal, the
    second half of the run), and `description` (the ground in words). With `grid` (a spacing,
    N), every push of that grid up to `max` is run too, each way, adding for each side
    `<side>_first_fall` (the smallest push of the grid not survived, NaN if none),
    `<side>_last_walk` (the largest survived, NaN if none) and `<side>_walks_above_first_fall`
    (pushes above the first fall that walk: windows the bisection cannot see)."""
    import tempfile
    if isinstance(gaits, (str, os.PathLike, Gait)):
        gaits = [gaits]
    eps = [float(e) for e in (eps_c if isinstance(eps_c, (list, tuple, np.ndarray)) else [eps_c])]
    gj = json.dumps(_ground_list(ground), allow_nan=False)
    src = "" if model is None else (model._source if isinstance(model, Model) else os.fspath(model))
    rows = []
    nan = lambda v: float("nan") if v is None else v  # noqa: E731 (a grid's "none")
    with tempfile.TemporaryDirectory(prefix="hzd-ndob-tolerance-") as tmp:
        for i, g in enumerate(gaits):
            if isinstance(g, Gait):
                name, path, m = g.path, g.path, src or g.model
                if not os.path.isfile(g.path):
                    # A design (or a built-in read): its text, in a file for the runs.
                    path = os.path.join(tmp, f"gait-{i}.toml")
                    g.write(path)
            else:
                name = path = os.fspath(g)
                m = src
            out = json.loads(_core.push_tolerance(path, m, gj, eps, float(tol), float(max),
                                                  None if grid is None else float(grid)))
            for gm in out:
                u = gm["unpushed"]
                for r in gm["rows"]:
                    label = {"none": "nominal", "hybrid": "NDOB"}.get(r["observer"], r["observer"])
                    rows.append(dict(gait=name, ground=gm["ground"], eps_c=r["eps_c"],
                                     controller=label, backward=r["backward"],
                                     forward=r["forward"],
                                     backward_ended_by=_kind(r["backward_ended_by"]),
                                     forward_ended_by=_kind(r["forward_ended_by"]),
                                     runs=r["runs"], walks_unpushed=u["walks"],
                                     speed=u["speed"], step_time=u["step_time"],
                                     description=gm["description"]))
                    for side in ("backward", "forward") if grid is not None else ():
                        g = r[f"{side}_grid"]
                        rows[-1][f"{side}_first_fall"] = nan(g["first_fall"])
                        rows[-1][f"{side}_last_walk"] = nan(g["last_walk"])
                        rows[-1][f"{side}_walks_above_first_fall"] = g["walks_above_first_fall"]
    return pd.DataFrame(rows)


class FloatingMap:
    """A floating base in your simulator's or robot's conventions → the model's pinned state
    (fixed labelling), built once and then called every control period (`pinned` is the fast
    path). The model's conventions: x forward, z up, angles about −y (a positive pitch turns
    the base's z axis towards −x, as a MuJoCo hinge about (0, −1, 0) does), the
    joints in `model.joints[1:]` order with the URDF's axes. Yours are given as `pitch` ("-y":
    the model's; "+y": the opposite) and, for each model joint, its position in your joint
    vector (`joints`: your joint names in your order, matched to the model's by name) and
    sign (`signs`: +1 or −1 per model joint; default +1). `from_mujoco` reads all of that
    from a MuJoCo model's joint axes."""

    def __init__(self, model, frame: str = "torso", pitch: str = "-y", joints=None, signs=None):
        self.model = model if isinstance(model, Model) else Model(model)
        names = self.model.joints[1:]
        theirs = list(names) if joints is None else [str(j) for j in joints]
        missing = [n for n in names if n not in theirs]
        if missing or len(theirs) != len(names):
            raise Error(f"FloatingMap joints: expected the model's joints {names} in your order,"
                        f" got {theirs}" + (f" (missing {missing})" if missing else ""))
        order = [theirs.index(n) for n in names]
        signs = [1.0] * len(names) if signs is None else [float(x) for x in signs]
        if pitch not in ("-y", "+y"):
            raise Error(f"FloatingMap pitch: expected \"-y\" or \"+y\", got {pitch!r}")
        self.joints, self.signs, self.pitch = theirs, signs, pitch
        self._map = _core.FloatingMap(self.model._m, frame, 1.0 if pitch == "-y" else -1.0,
                                      order, signs)
        self._fast = self._map.pinned

    @classmethod
    def from_mujoco(cls, model, mj_model, frame: str = "torso", pitch_joint=None, names=None):
        """The map for a MuJoCo model of the robot with a planar floating base (two slides and
        a hinge `pitch_joint`, default the first hinge; the tree rooted at the base body, whose
        frame is the model's `frame`, upright at zero pitch, the legs as at the model's q = 0):
        each model joint is the MuJoCo hinge of the same name (or `names[model_joint]`), its
        sign from the hinge's axis and from which way round the two trees hold it. `map.joint_qpos`,
        `map.joint_dof`, `map.base_qpos`, `map.base_dof` index `data.qpos` / `data.qvel`."""
        import mujoco
        m = model if isinstance(model, Model) else Model(model)
        hinges = [j for j in range(mj_model.njnt) if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        slides = [j for j in range(mj_model.njnt) if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
        jname = lambda j: mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if pitch_joint is None:
            if not hinges:
                raise Error("FloatingMap.from_mujoco: the MuJoCo model has no hinge joint")
            pitch = hinges[0]
        else:
            pitch = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, pitch_joint)
            if pitch < 0:
                raise Error(f"FloatingMap.from_mujoco: no joint {pitch_joint!r}")
        if len(slides) < 2:
            raise Error("FloatingMap.from_mujoco: a planar floating base needs two slide joints (x, z)")
        axis = lambda j: float(mj_model.jnt_axis[j][1])
        for j in [pitch] + [h for h in hinges if h != pitch]:
            a = mj_model.jnt_axis[j]
            if abs(abs(a[1]) - 1.0) > 1e-9:
                raise Error(f"FloatingMap.from_mujoco: hinge {jname(j)!r} has axis {list(a)}, not ±y")
        names = names or {}
        want = [names.get(n, n) for n in m.joints[1:]]
        mj_joints = [jname(h) for h in hinges if h != pitch]
        missing = [w for w in want if w not in mj_joints]
        if missing:
            raise Error(f"FloatingMap.from_mujoco: no MuJoCo hinge for {missing} (hinges: {mj_joints});"
                        " give names={model_joint: mujoco_joint}")
        ids = [mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, w) for w in want]
        model_signs = m._m.axis_signs[1:]
        # Yours turns a child by a_y θ about +y; the model's by −s q about +y: q = −a_y s θ,
        # and the other way round for the model's joints between its stance pivot and `frame`
        # (a tree rooted at `frame` has their parent and child swapped).
        flipped = m._m.on_path_to(frame)[1:]
        signs = [-axis(j) * s * (-1.0 if f else 1.0) for j, s, f in zip(ids, model_signs, flipped)]
        fm = cls(m, frame, "-y" if axis(pitch) < 0 else "+y", joints=m.joints[1:], signs=signs)
        fm.joint_qpos = np.array([mj_model.jnt_qposadr[j] for j in ids])
        fm.joint_dof = np.array([mj_model.jnt_dofadr[j] for j in ids])
        x, z = slides[0], slides[1]
        fm.base_qpos = np.array([mj_model.jnt_qposadr[x], mj_model.jnt_qposadr[z], mj_model.jnt_qposadr[pitch]])
        fm.base_dof = np.array([mj_model.jnt_dofadr[x], mj_model.jnt_dofadr[z], mj_model.jnt_dofadr[pitch]])
        return fm

    def pinned(self, base, base_rate, joints, joint_rates):
        """`(q, qd)`: the model's pinned state (fixed labelling) of your base `[x, z, pitch]`,
        its rates, and your joints and rates (float64 numpy vectors take the fast path)."""
        try:
            return self._fast(base, base_rate, joints, joint_rates)
        except TypeError:
            n = self.model.nq - 1
            return self._fast(_vector("base", base, 3), _vector("base_rate", base_rate, 3),
                              _vector("joints", joints, n), _vector("joint_rates", joint_rates, n))

    def pinned_mujoco(self, data):
        """`(q, qd)` from MuJoCo's `data` (a map made by `from_mujoco`)."""
        return self._fast(data.qpos[self.base_qpos], data.qvel[self.base_dof],
                          data.qpos[self.joint_qpos], data.qvel[self.joint_dof])


def pinned_from_floating(model, frame: str, base, base_rate, joints, joint_rates) -> Dict[str, Any]:
    """A planar floating-base state (base frame `frame`: [x, z, pitch] and rates, the N − 1
    joints and rates) as the model's pinned state in the fixed labelling: dict with q, qd and
    both feet's world positions and velocities (`feet`, `feet_velocity`: 2×2, first leg first)."""
    m = model if isinstance(model, Model) else Model(model)
    n = m.nq
    q, qd, feet, feet_v = _core.pinned_from_floating(
        m._m, frame, tuple(_vector("base", base, 3)), tuple(_vector("base_rate", base_rate, 3)),
        list(_vector("joints", joints, n - 1)), list(_vector("joint_rates", joint_rates, n - 1)))
    return dict(q=np.array(q), qd=np.array(qd), feet=np.array(feet), feet_velocity=np.array(feet_v))


def floating_from_pinned(model, frame: str, stance: str, q, qd, foot=(0.0, 0.0)) -> Dict[str, Any]:
    """The floating-base state (base frame `frame`) of the model's coordinates (q, qd) for the
    leg `stance` ("first" | "second") in stance, that foot at `foot` ([x, z]) and at rest: dict
    with base ([x, z, pitch]), base_rate, joints and joint_rates (the N − 1 joints, fixed
    labelling); `pinned_from_floating` inverts it."""
    m = model if isinstance(model, Model) else Model(model)
    n = m.nq
    base, rate, joints, joint_rates = _core.floating_from_pinned(
        m._m, frame, stance, list(_vector("q", q, n)), list(_vector("qd", qd, n)),
        tuple(_vector("foot", foot, 2)))
    return dict(base=np.array(base), base_rate=np.array(rate), joints=np.array(joints),
                joint_rates=np.array(joint_rates))

