//! `hzd_ndob._core`: the Rust library behind the Python package `hzd_ndob` (PyO3). Thin: every
//! number comes from the library's own functions (the ones the CLI calls), and results that the
//! CLI writes as JSON or CSV cross over as that same text, so Python sees exactly the CLI's
//! numbers. Long computations release the GIL. The Python layer (`hzd_ndob/__init__.py`) checks
//! shapes and builds the numpy arrays and pandas tables.

use hzd_ndob::gait::design::{design, DesignSettings};
use hzd_ndob::gait::start::first_gait;
use hzd_ndob::gait::GaitFile;
use hzd_ndob::model::{forward_dynamics, AnyModel, Data, Model as RModel, VecN};
use hzd_ndob::output::report::gait_report;
use hzd_ndob::output::report::{dynamics_report, finite_report, impact_report};
use hzd_ndob::output::{impacts_csv, timeseries_csv};
use hzd_ndob::scenario::{ModelCache, Scenario};
use hzd_ndob::sweep::Sweep;
use hzd_ndob::with_model;
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

pyo3::create_exception!(
    hzd_ndob,
    Error,
    pyo3::exceptions::PyValueError,
    "A model, gait, scenario or sweep that cannot be used, or a computation that failed; the message is the CLI's one line."
);

fn err(e: impl std::fmt::Display) -> PyErr {
    Error::new_err(e.to_string().replace('\n', " "))
}

/// A robot model (read-only): a built-in name or a description/URDF path.
#[pyclass(frozen, module = "hzd_ndob._core")]
struct Model {
    inner: AnyModel,
}

/// A leg by its name ("first" or "second").
fn leg(stance: &str) -> PyResult<hzd_ndob::runtime::Leg> {
    match stance {
        "first" => Ok(hzd_ndob::runtime::Leg::First),
        "second" => Ok(hzd_ndob::runtime::Leg::Second),
        other => Err(err(format!(
            "stance = \"{other}\": expected \"first\" or \"second\""
        ))),
    }
}

/// `repr(x)`, for messages.
fn repr(x: &Bound<'_, PyAny>) -> String {
    x.repr().map_or_else(|_| "?".into(), |r| r.to_string())
}

/// `x` as `n` numbers: a float64 numpy vector of length `n` copied at once; anything else
/// through the Python layer's `_vector` (which converts, checks and names the argument).
fn vector(py: Python<'_>, name: &str, x: &Bound<'_, PyAny>, n: usize) -> PyResult<[f64; 7]> {
    if let Ok(a) = x.downcast::<PyArray1<f64>>() {
        let (v, len) = copied(a)?;
        if len == n {
            return Ok(v);
        }
    }
    let converted = py
        .import("hzd_ndob")?
        .getattr("_vector")?
        .call1((name, x, n))?;
    let a = converted.downcast::<PyArray1<f64>>()?;
    Ok(copied(a)?.0)
}

/// `True`/`False` (or numpy's booleans), else an error naming the argument.
fn boolean(name: &str, x: &Bound<'_, PyAny>) -> PyResult<bool> {
    if let Ok(b) = x.downcast::<pyo3::types::PyBool>() {
        return Ok(b.is_true());
    }
    let numpy_bool = x
        .get_type()
        .name()
        .is_ok_and(|t| t == "bool" || t == "bool_");
    if numpy_bool {
        return x.is_truthy();
    }
    Err(err(format!(
        "{name}: must be True or False, got {}",
        repr(x)
    )))
}

/// A float64 vector of at most 7 entries (any strides) copied out of numpy without numpy's
/// borrow tracking (the GIL is held and nothing runs Python between the read and the copy):
/// the hot calls' inputs. Longer arrays are an error.
fn copied(a: &Bound<'_, PyArray1<f64>>) -> PyResult<([f64; 7], usize)> {
    // SAFETY: the array is read under the GIL and copied at once; no Python code runs between.
    let v = unsafe { a.as_array() };
    if v.len() > 7 {
        return Err(err(format!("expected at most 7 entries, got {}", v.len())));
    }
    let mut out = [0.0; 7];
    for (o, x) in out.iter_mut().zip(v.iter()) {
        *o = *x;
    }
    Ok((out, v.len()))
}

fn check_len(what: &str, v: &[f64], n: usize) -> PyResult<()> {
    if v.len() != n {
        return Err(err(format!(
            "{what}: expected shape ({n},), got ({},)",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(err(format!(
            "{what}: every entry must be a finite number, got {what}[{i}] = {}",
            v[i]
        )));
    }
    Ok(())
}

fn forward_one<const N: usize>(
    m: &RModel<N>,
    data: &mut Data<N>,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    out: &mut [f64],
) -> Result<(), String> {
    let q = VecN::<N>::from_column_slice(q);
    let qd = VecN::<N>::from_column_slice(qd);
    let tau = m.actuation(u);
    let qdd = forward_dynamics(m, data, &q, &qd, &tau).map_err(|e| e.to_string())?;
    out.copy_from_slice(qdd.as_slice());
    Ok(())
}

#[pymethods]
impl Model {
    #[new]
    fn new(py: Python<'_>, name: &str) -> PyResult<Self> {
        let name = name.to_string();
        let inner = py.allow_threads(|| AnyModel::load(&name)).map_err(err)?;
        Ok(Model { inner })
    }

    /// Each joint's axis sign: the model's coordinate `q_i` turns its body by `sign_i q_i`
    /// about −y (MuJoCo: a hinge about `(0, −sign_i, 0)`).
    #[getter]
    fn axis_signs(&self) -> Vec<f64> {
        with_model!(&self.inner, m => m.sign.to_vec())
    }

    /// For each joint, whether it lies on the path from the stance pivot to `frame`'s body (a
    /// tree rooted at that frame turns those joints the other way round).
    fn on_path_to(&self, frame: &str) -> PyResult<Vec<bool>> {
        with_model!(&self.inner, m => {
            let f = hzd_ndob::runtime::base_frame(m, frame).map_err(err)?;
            Ok(m.ancestor[m.frames[f].body].to_vec())
        })
    }

    /// The model's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }

    /// The joints, in coordinate order (joint 0 is the stance-foot pivot).
    #[getter]
    fn joints(&self) -> Vec<String> {
        with_model!(&self.inner, m => m.joint_names.clone())
    }

    /// The number of joints.
    #[getter]
    fn nq(&self) -> usize {
        self.inner.nq()
    }

    /// `model dynamics --json` at (q, qd), as JSON text.
    fn dynamics_json(&self, q: Vec<f64>, qd: Vec<f64>) -> PyResult<String> {
        let n = self.inner.nq();
        check_len("q", &q, n)?;
        check_len("qd", &qd, n)?;
        with_model!(&self.inner, m => {
            let mut d = Data::new(m);
            finite_report(dynamics_report(m, &mut d, &VecN::from_column_slice(&q), &VecN::from_column_slice(&qd)))
                .map(|v| v.to_string())
                .map_err(err)
        })
    }

    /// `model impact --json` at (q, qd), as JSON text.
    fn impact_json(&self, q: Vec<f64>, qd: Vec<f64>) -> PyResult<String> {
        let n = self.inner.nq();
        check_len("q", &q, n)?;
        check_len("qd", &qd, n)?;
        with_model!(&self.inner, m => {
            let mut d = Data::new(m);
            impact_report(m, &mut d, &VecN::from_column_slice(&q), &VecN::from_column_slice(&qd))
                .map_err(|e| e.to_string())
                .and_then(finite_report)
                .map(|v| v.to_string())
                .map_err(err)
        })
    }

    /// The model as MuJoCo MJCF text (`hzd_ndob::runtime::mjcf`).
    #[pyo3(signature = (foot_radius=0.005, timestep=0.0005, solref=(0.002, 1.0)))]
    fn mjcf(&self, foot_radius: f64, timestep: f64, solref: (f64, f64)) -> String {
        let o = hzd_ndob::runtime::MjcfOptions {
            foot_radius,
            timestep,
            solref: [solref.0, solref.1],
        };
        with_model!(&self.inner, m => hzd_ndob::runtime::mjcf(m, &o))
    }

    /// q̈ from `M q̈ + h = B u` (u: the N−1 actuated torques).
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
        u: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.inner.nq();
        let (q, qd, u) = (q.as_slice()?, qd.as_slice()?, u.as_slice()?);
        check_len("q", q, n)?;
        check_len("qd", qd, n)?;
        check_len("u", u, n - 1)?;
        let mut out = vec![0.0; n];
        with_model!(&self.inner, m => {
            let mut d = Data::new(m);
            forward_one(m, &mut d, q, qd, u, &mut out).map_err(err)?;
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// [`Model::forward_dynamics`] for every row of Q, QD (n × N) and U (n × N−1), without the
    /// GIL.
    fn forward_dynamics_batch<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'py, f64>,
        qd: PyReadonlyArray2<'py, f64>,
        u: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.nq();
        let rows = q.shape()[0];
        for (what, a, cols) in [("Q", &q, n), ("QD", &qd, n), ("U", &u, n - 1)] {
            if a.shape() != [rows, cols] {
                return Err(err(format!(
                    "{what} has shape {:?}; expected ({rows}, {cols})",
                    a.shape()
                )));
            }
        }
        let (qs, qds, us) = (q.as_slice()?, qd.as_slice()?, u.as_slice()?);
        let inner = &self.inner;
        let mut out = vec![0.0; rows * n];
        py.allow_threads(|| {
            with_model!(inner, m => {
                let mut d = Data::new(m);
                for r in 0..rows {
                    let (a, b) = (r * n, r * n + n);
                    let ur = &us[r * (n - 1)..(r + 1) * (n - 1)];
                    if let Err(e) = forward_one(m, &mut d, &qs[a..b], &qds[a..b], ur, &mut out[a..b]) {
                        return Err(format!("row {r}: {e}"));
                    }
                }
                Ok(())
            })
        })
        .map_err(err)?;
        PyArray1::from_vec(py, out).reshape([rows, n])
    }
}

/// A simulated scenario: what `hzd-ndob run` writes, as text.
#[pyclass(frozen, module = "hzd_ndob._core")]
struct RunOutput {
    /// `summary.json`.
    #[pyo3(get)]
    summary_json: String,
    /// `timeseries.csv`.
    #[pyo3(get)]
    timeseries_csv: String,
    /// `impacts.csv`.
    #[pyo3(get)]
    impacts_csv: String,
}

fn run_scenario(sc: &Scenario) -> Result<RunOutput, String> {
    with_model!(sc.model(), m => {
        let t0 = std::time::Instant::now();
        if sc.is_floating() {
            let run = sc.run_floating(m).map_err(|e| e.to_string())?;
            let compute = t0.elapsed().as_secs_f64();
            let (mut ts, mut im) = (Vec::new(), Vec::new());
            hzd_ndob::output::floating_timeseries_csv(&mut ts, &m.joint_names, &run.run).map_err(|e| e.to_string())?;
            hzd_ndob::output::floating_impacts_csv(&mut im, &run.run).map_err(|e| e.to_string())?;
            return Ok(RunOutput {
                summary_json: run.summary(sc, m, compute).to_string(),
                timeseries_csv: String::from_utf8_lossy(&ts).into_owned(),
                impacts_csv: String::from_utf8_lossy(&im).into_owned(),
            });
        }
        let run = sc.run(m).map_err(|e| e.to_string())?;
        let compute = t0.elapsed().as_secs_f64();
        let (mut ts, mut im) = (Vec::new(), Vec::new());
        timeseries_csv(&mut ts, &m.joint_names, &run.result).map_err(|e| e.to_string())?;
        impacts_csv(&mut im, &m.joint_names, &run.result).map_err(|e| e.to_string())?;
        Ok(RunOutput {
            summary_json: run.summary(sc, m, compute).to_string(),
            timeseries_csv: String::from_utf8_lossy(&ts).into_owned(),
            impacts_csv: String::from_utf8_lossy(&im).into_owned(),
        })
    })
}

/// Check a scenario (TOML text; `path` names it and anchors its relative paths) without running it.
#[pyfunction]
fn check_scenario(py: Python<'_>, text: &str, path: &str) -> PyResult<String> {
    let (text, path) = (text.to_string(), path.to_string());
    py.allow_threads(|| Scenario::parse(&text, &path).map(|s| s.name()))
        .map_err(err)
}

/// Run a scenario given as TOML text (`path` names it and anchors its relative paths).
#[pyfunction]
fn run_scenario_text(py: Python<'_>, text: &str, path: &str) -> PyResult<RunOutput> {
    let (text, path) = (text.to_string(), path.to_string());
    py.allow_threads(|| {
        let sc = Scenario::parse_with(&text, &path, &ModelCache::default())
            .map_err(|e| e.to_string())?;
        run_scenario(&sc)
    })
    .map_err(err)
}

/// A gait by built-in name or file, with the model to run it on: `model`, or (`""`) the one
/// its file records.
fn gait_and_model(gait: &str, model: String) -> Result<(GaitFile, String, String), String> {
    let (file, path) = hzd_ndob::gait::builtin::load(gait, gait).map_err(|e| e.to_string())?;
    let model = if model.is_empty() {
        file.model_source(&path)
    } else {
        model
    };
    Ok((file, path, model))
}

/// `v` held to `limit`, or `hz.Error` naming the option `name`.
fn within(limit: hzd_ndob::limits::Limit, name: &str, v: f64) -> PyResult<f64> {
    limit.check(v).map_err(|e| err(format!("{name}: {e}")))
}

/// A jump map by its word (`paper`, `continuous`, …), or `hz.Error`.
fn jump_map(word: &str) -> PyResult<hzd_ndob::observer::JumpMap> {
    serde_json::from_value(serde_json::Value::String(word.into()))
        .map_err(|e| err(format!("jump: {e}")))
}

/// `hzd-ndob reproduce`: the paper's experiment written into `out`; `summary.json` as text.
#[pyfunction]
#[pyo3(signature = (out, gait, push, eps, eps_c, jump, integrator))]
#[allow(clippy::too_many_arguments)]
fn reproduce(
    py: Python<'_>,
    out: &str,
    gait: &str,
    push: f64,
    eps: f64,
    eps_c: f64,
    jump: &str,
    integrator: &str,
) -> PyResult<String> {
    let jump = jump_map(jump)?;
    let integrator: hzd_ndob::sim::Integrator =
        serde_json::from_value(serde_json::Value::String(integrator.into()))
            .map_err(|e| err(format!("integrator: {e}")))?;
    let settings = hzd_ndob::analysis::paper::PaperSettings {
        gait: gait.to_string(),
        push,
        eps_c,
        observer: hzd_ndob::observer::NdobSettings { eps, jump },
        integrator,
        ..Default::default()
    };
    let out = std::path::PathBuf::from(out);
    py.allow_threads(|| -> Result<String, String> {
        hzd_ndob::output::paper::reproduce(&out, &settings).map_err(|e| e.to_string())?;
        let p = out.join("summary.json");
        std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))
    })
    .map_err(err)
}

/// The unit of each column of `timeseries.csv` / `impacts.csv` (as the `.units.json` sidecars).
#[pyfunction]
fn column_units(columns: Vec<String>) -> Vec<(String, String)> {
    columns
        .into_iter()
        .map(|c| {
            let u = hzd_ndob::output::column_unit(&c).to_string();
            (c, u)
        })
        .collect()
}

/// A sweep's header and its number of runs.
#[pyfunction]
fn sweep_plan(py: Python<'_>, path: &str) -> PyResult<(Vec<String>, usize)> {
    let path = path.to_string();
    py.allow_threads(|| Sweep::read(&path).map(|s| (s.columns(), s.len())))
        .map_err(err)
}

/// Rows `start..end` of a sweep's table (run order), computed on `threads` threads (0: all
/// cores), without the GIL.
#[pyfunction]
#[pyo3(signature = (path, start, end, threads=0))]
fn sweep_rows(
    py: Python<'_>,
    path: &str,
    start: usize,
    end: usize,
    threads: usize,
) -> PyResult<Vec<Vec<String>>> {
    let path = path.to_string();
    py.allow_threads(|| -> Result<Vec<Vec<String>>, String> {
        let sweep = Sweep::read(&path).map_err(|e| e.to_string())?;
        if start > end || end > sweep.len() {
            return Err(format!(
                "runs {start}..{end} are outside the sweep's {} runs",
                sweep.len()
            ));
        }
        let mut b = rayon::ThreadPoolBuilder::new();
        if threads > 0 {
            b = b.num_threads(threads);
        }
        let pool = b.build().map_err(|e| e.to_string())?;
        use rayon::prelude::*;
        Ok(pool.install(|| {
            (start..end)
                .into_par_iter()
                .map(|i| sweep.run_one(i))
                .collect()
        }))
    })
    .map_err(err)
}

/// A gait's TOML text and its path: a built-in gait name or a gait file.
#[pyfunction]
fn gait_text(name: &str) -> PyResult<(String, String)> {
    if let Some(text) = hzd_ndob::gait::builtin::gait_text(name) {
        return Ok((
            text.to_string(),
            hzd_ndob::gait::builtin::builtin_path(name),
        ));
    }
    let text = std::fs::read_to_string(name).map_err(|e| err(format!("{name}: {e}")))?;
    GaitFile::parse(&text, name).map_err(err)?;
    Ok((text, name.to_string()))
}

/// The model a gait's text records (its `model_file` resolved against `path`, else its name).
#[pyfunction]
fn gait_model(text: &str, path: &str) -> PyResult<String> {
    Ok(GaitFile::parse(text, path).map_err(err)?.model_source(path))
}

/// The gait text to write at `out`, recording `model` relative to it.
#[pyfunction]
fn gait_for_file(text: &str, path: &str, model: &str, out: &str) -> PyResult<String> {
    let mut f = GaitFile::parse(text, path).map_err(err)?;
    f.record_model_source(model, out);
    Ok(f.to_toml())
}

/// `gait analyze --json` of a gait's text on `model`, as JSON text.
#[pyfunction]
#[pyo3(signature = (text, path, model, eps_c, poincare, eps, jump))]
#[allow(clippy::too_many_arguments)]
fn gait_analyze(
    py: Python<'_>,
    text: &str,
    path: &str,
    model: &str,
    eps_c: f64,
    poincare: bool,
    eps: f64,
    jump: &str,
) -> PyResult<String> {
    let maps = hzd_ndob::output::report::MapSettings {
        eps_c: within(hzd_ndob::limits::EPS_C, "eps_c", eps_c)?,
        eps: within(hzd_ndob::limits::OBSERVER_EPS, "eps", eps)?,
        jump: jump_map(jump)?,
        poincare,
    };
    let (text, path, model) = (text.to_string(), path.to_string(), model.to_string());
    py.allow_threads(|| -> Result<String, String> {
        let file = GaitFile::parse(&text, &path).map_err(|e| e.to_string())?;
        let m = AnyModel::load(&model).map_err(|e| e.to_string())?;
        with_model!(&m, m => {
            let r = gait_report(m, &file, &path, maps).map_err(|e| e.to_string())?;
            serde_json::to_string(&r).map_err(|e| e.to_string())
        })
    })
    .map_err(err)
}

/// The grounds of `push_tolerance`, from JSON: a name or file path each, or a `[plant]`
/// table as an object (`kind` "floating" unless given; `name` optional).
fn grounds_of(json: &str) -> Result<Vec<hzd_ndob::analysis::ground::GroundChoice>, String> {
    use hzd_ndob::analysis::ground::GroundChoice;
    let list: Vec<serde_json::Value> =
        serde_json::from_str(json).map_err(|e| format!("ground: {e}"))?;
    list.into_iter()
        .enumerate()
        .map(|(i, v)| match v {
            serde_json::Value::String(s) => GroundChoice::parse(&s).map_err(|e| e.to_string()),
            serde_json::Value::Object(mut o) => {
                let name = match o.remove("name") {
                    Some(serde_json::Value::String(n)) => n,
                    Some(x) => return Err(format!("ground[{i}].name = {x}: expected a string")),
                    None => format!("ground[{i}]"),
                };
                o.entry("kind").or_insert("floating".into());
                let plant = serde_json::from_value(serde_json::Value::Object(o))
                    .map_err(|e| format!("ground[{i}]: {e}"))?;
                Ok(GroundChoice { name, plant })
            }
            x => Err(format!(
                "ground[{i}] = {x}: expected a name (\"rigid\", \"mujoco\", \"mujoco-0.005\"), a file or a dict"
            )),
        })
        .collect()
}

/// `push-tolerance --ground … [--grid] --out` for one gait (a built-in name or a file) on
/// `model` (`""`: the gait's), as JSON text: the margins on each ground (the rigid model
/// first).
#[pyfunction]
#[pyo3(signature = (gait, model, grounds, eps_c, tol, max, grid=None))]
#[allow(clippy::too_many_arguments)]
fn push_tolerance(
    py: Python<'_>,
    gait: &str,
    model: &str,
    grounds: &str,
    eps_c: Vec<f64>,
    tol: f64,
    max: f64,
    grid: Option<f64>,
) -> PyResult<String> {
    use hzd_ndob::analysis::ground::{ground_margins, GroundChoice};
    let (gait, model, grounds) = (gait.to_string(), model.to_string(), grounds.to_string());
    py.allow_threads(|| -> Result<String, String> {
        hzd_ndob::analysis::tolerance::check_search(&eps_c, tol, max)?;
        if let Some(g) = grid {
            hzd_ndob::analysis::tolerance::check_grid(g, max)?;
        }
        let list = GroundChoice::beside_rigid(grounds_of(&grounds)?);
        let (_, _, model) = gait_and_model(&gait, model)?;
        let models = ModelCache::default();
        let base = hzd_ndob::analysis::tolerance::tolerance_scenario(&model, &gait, &models)
            .map_err(|e| e.to_string())?;
        let margins = ground_margins(&base, &models, &list, &eps_c, tol, max, grid)
            .map_err(|e| e.to_string())?;
        serde_json::to_string(&margins).map_err(|e| e.to_string())
    })
    .map_err(err)
}

/// `hzd-ndob iss-study` for one gait (a built-in name or a file) on `model` (`""`: the
/// gait's), as the JSON text of its `iss-study.json`.
#[pyfunction]
#[pyo3(signature = (gait, model, families, amplitudes, duration, eps, eps_c))]
#[allow(clippy::too_many_arguments)]
fn iss_study(
    py: Python<'_>,
    gait: &str,
    model: &str,
    families: Vec<String>,
    amplitudes: Vec<f64>,
    duration: f64,
    eps: f64,
    eps_c: f64,
) -> PyResult<String> {
    use hzd_ndob::analysis::iss::{Family, IssSettings};
    // `None` from Python (the defaults) comes as an empty list.
    let base = IssSettings::default();
    let families = match families.is_empty() {
        true => base.families,
        false => (families.iter())
            .map(|w| Family::parse(w).map_err(|e| err(format!("families: {e}"))))
            .collect::<PyResult<Vec<_>>>()?,
    };
    let settings = IssSettings {
        families,
        amplitudes: match amplitudes.is_empty() {
            true => base.amplitudes,
            false => amplitudes,
        },
        duration: within(hzd_ndob::limits::DURATION, "duration", duration)?,
        eps: within(hzd_ndob::limits::OBSERVER_EPS, "eps", eps)?,
        eps_c: within(hzd_ndob::limits::EPS_C, "eps_c", eps_c)?,
    };
    let (gait, model) = (gait.to_string(), model.to_string());
    py.allow_threads(|| -> Result<String, String> {
        let (file, path, model) = gait_and_model(&gait, model)?;
        let m = AnyModel::load(&model).map_err(|e| e.to_string())?;
        with_model!(&m, m => {
            let g = file.to_gait(m, &path).map_err(|e| e.to_string())?;
            let study = hzd_ndob::analysis::iss::iss_study(m, &g, &settings)
                .map_err(|e| e.to_string())?;
            serde_json::to_string(&study).map_err(|e| e.to_string())
        })
    })
    .map_err(err)
}

/// `hzd-ndob benchmark`: the observers side by side (`analysis::benchmark`), as JSON.
#[pyfunction]
#[pyo3(signature = (gait, model, eps, eps_grid, ground, random_runs, random_amplitude, tol, max, calls))]
#[allow(clippy::too_many_arguments)]
fn benchmark(
    py: Python<'_>,
    gait: &str,
    model: &str,
    eps: f64,
    eps_grid: Vec<f64>,
    ground: Option<String>,
    random_runs: u64,
    random_amplitude: f64,
    tol: f64,
    max: f64,
    calls: usize,
) -> PyResult<String> {
    use hzd_ndob::analysis::benchmark::BenchmarkSettings;
    if !(1..=1000).contains(&random_runs) {
        return Err(err(format!(
            "random_runs: {random_runs} is not in 1..=1000"
        )));
    }
    let base = BenchmarkSettings::default();
    let (gait, model) = (gait.to_string(), model.to_string());
    py.allow_threads(|| -> Result<String, String> {
        let (_, _, model) = gait_and_model(&gait, model)?;
        let settings = BenchmarkSettings {
            model,
            gait,
            eps,
            eps_grid: match eps_grid.is_empty() {
                true => base.eps_grid,
                false => eps_grid,
            },
            ground,
            random_seeds: (1..=random_runs).collect(),
            random_amplitude,
            tol,
            max,
            calls,
        };
        let b = hzd_ndob::analysis::benchmark::benchmark(&settings).map_err(|e| e.to_string())?;
        serde_json::to_string(&b).map_err(|e| e.to_string())
    })
    .map_err(err)
}

/// The contrast design's options, taken out of `v` (`None`: no `ground`/`contrast`):
/// `ground`, `contrast` (N), `contrast_margin`, `speeds`, `contrast_step`, `contrast_reach`,
/// `contrast_grid`.
struct ContrastOptions {
    ground: hzd_ndob::analysis::ground::GroundChoice,
    push: f64,
    margin: f64,
    speeds: Option<Vec<f64>>,
    step: f64,
    reach: f64,
    grid: f64,
}

fn contrast_options(v: &mut serde_json::Value) -> Result<Option<ContrastOptions>, String> {
    let Some(obj) = v.as_object_mut() else {
        return Ok(None);
    };
    let (ground, push) = (obj.remove("ground"), obj.remove("contrast"));
    let mut take = |k: &str, default: f64| match obj.remove(k) {
        None | Some(serde_json::Value::Null) => Ok(default),
        Some(x) => x.as_f64().ok_or(format!("{k} = {x}: expected a number")),
    };
    let (margin, step, reach, grid) = (
        take("contrast_margin", 2.0)?,
        take("contrast_step", 1.0)?,
        take("contrast_reach", 12.0)?,
        take("contrast_grid", hzd_ndob::analysis::contrast::DEFAULT_GRID)?,
    );
    let speeds = match obj.remove("speeds") {
        None | Some(serde_json::Value::Null) => None,
        Some(serde_json::Value::Array(a)) => Some(
            a.iter()
                .map(|x| x.as_f64().ok_or(format!("speeds: {x} is not a number")))
                .collect::<Result<Vec<_>, _>>()?,
        ),
        Some(x) => return Err(format!("speeds = {x}: expected a list of speeds (m/s)")),
    };
    let (ground, push) = match (ground, push) {
        (None, None) => return Ok(None),
        (Some(g), Some(p)) => (g, p),
        _ => return Err("give ground and contrast together (the ground the contrast is designed on, and the push in N)".into()),
    };
    let ground = match ground {
        serde_json::Value::String(g) => {
            hzd_ndob::analysis::ground::GroundChoice::parse(&g).map_err(|e| e.to_string())?
        }
        serde_json::Value::Array(_) => {
            return Err("ground: give one ground for a contrast design".into())
        }
        other => grounds_of(&serde_json::Value::Array(vec![other]).to_string())?.remove(0),
    };
    let push = push
        .as_f64()
        .ok_or(format!("contrast = {push}: expected a number (N)"))?;
    Ok(Some(ContrastOptions {
        ground,
        push,
        margin,
        speeds,
        step,
        reach,
        grid,
    }))
}

/// `gait design --ground … --contrast …` from Python: the kept gait's text and the scan.
fn design_contrast<const N: usize>(
    m: &RModel<N>,
    model: &str,
    options: &str,
    start: &hzd_ndob::gait::Gait<N>,
    c: ContrastOptions,
    design: DesignSettings,
    eps_c: f64,
) -> Result<(String, String), String> {
    use hzd_ndob::analysis::contrast::{design_for_contrast, ContrastSettings};
    let s = ContrastSettings {
        ground: c.ground,
        push: c.push,
        margin: c.margin,
        speeds: c.speeds.unwrap_or_else(|| vec![design.speed]),
        eps_c,
        forward: design.sustained_push.map_or(10.0, |r| r[1]),
        reach: c.reach,
        step: c.step,
        tol: 0.1,
        grid: c.grid,
        design,
    };
    let r = design_for_contrast(m, model, start, &s).map_err(|e| e.to_string())?;
    let command = format!("hzd_ndob.Gait.design({model:?}, **{options})");
    let (Some(i), Some(kept)) = (r.chosen, r.kept_gait(&s, &command)) else {
        let why: Vec<String> = r
            .candidates
            .iter()
            .filter_map(|c| c.failed.clone())
            .collect();
        return Err(format!(
            "no design of the contrast scan is feasible: {}",
            why.join("; ")
        ));
    };
    let gait = &kept;
    let mut file = GaitFile::from_gait(gait);
    file.record_model_source(model, "./gait.toml");
    let closed_loop =
        hzd_ndob::analysis::poincare::closed_loop_of(m, gait, eps_c).map_err(|e| e.to_string())?;
    let info = serde_json::json!({
        "metrics": r.metrics, "violations": Vec::<String>::new(),
        "status": format!("contrast scan of {} designs", r.candidates.len()),
        "closed_loop": closed_loop,
        "contrast": {"ground": s.ground.name, "push": s.push, "margin": s.margin, "met": r.met(),
                     "chosen": i, "candidates": r.candidates},
    });
    Ok((file.to_toml(), info.to_string()))
}

/// Design options beyond [`DesignSettings`]: the Bézier degree, the starting gait and the ε_c
/// at which the result's closed loop is checked.
struct DesignExtras {
    degree: usize,
    start: Option<String>,
    eps_c: f64,
}

fn design_settings(v: &serde_json::Value) -> Result<(DesignSettings, DesignExtras), String> {
    let mut s = DesignSettings::default();
    let (mut degree, mut start, mut eps_c) = (5, None, 0.1);
    let obj = v
        .as_object()
        .ok_or("the design options must be keyword arguments")?;
    for (k, x) in obj {
        let num = || x.as_f64().ok_or(format!("{k} = {x}: expected a number"));
        match k.as_str() {
            "speed" => s.speed = num()?,
            // The backward side only: the same as sustained_push = (−|F|, 0).
            "min_sustained_push" => {
                if obj.contains_key("sustained_push") {
                    return Err("give min_sustained_push or sustained_push, not both (min_sustained_push = F is sustained_push = (-F, 0))".into());
                }
                s.sustained_push = if x.is_null() { None } else { Some([-num()?.abs(), 0.0]) }
            }
            "sustained_push" => {
                s.sustained_push = match x {
                    serde_json::Value::Null => None,
                    serde_json::Value::Array(a) => match &a[..] {
                        [b, f] => Some([
                            b.as_f64().ok_or(format!("{k} = {x}: expected two numbers"))?,
                            f.as_f64().ok_or(format!("{k} = {x}: expected two numbers"))?,
                        ]),
                        _ => return Err(format!("{k} = {x}: expected (backward, forward)")),
                    },
                    _ => return Err(format!("{k} = {x}: expected (backward, forward)")),
                }
            }
            "mid_clearance" => s.mid_clearance = num()?,
            "require_clearance" => s.require_clearance = x.as_bool().ok_or(format!("{k} = {x}: expected True or False"))?,
            "knee_margin" => s.knee_margin = num()?,
            "friction_fraction" => s.friction_fraction = num()?,
            "min_normal_fraction" => s.min_normal_fraction = num()?,
            "max_evaluations" => s.max_evaluations = x.as_u64().ok_or(format!("{k} = {x}: expected a whole number"))? as usize,
            "degree" => degree = x.as_u64().ok_or(format!("{k} = {x}: expected a whole number"))? as usize,
            "eps_c" => eps_c = hzd_ndob::limits::EPS_C.check(num()?).map_err(|e| format!("eps_c: {e}"))?,
            "start" => start = Some(x.as_str().ok_or(format!("{k} = {x}: expected a gait name or file"))?.to_string()),
            other => return Err(format!("unknown design option '{other}' (speed, min_sustained_push, sustained_push, degree, start, eps_c, mid_clearance, require_clearance, knee_margin, friction_fraction, min_normal_fraction, max_evaluations)")),
        }
    }
    s.check().map_err(|e| e.to_string())?;
    let max = hzd_ndob::gait::bezier::MAX_DEGREE;
    if !(3..=max).contains(&degree) {
        return Err(format!(
            "degree = {degree}: the Bézier degree must be from 3 to {max}"
        ));
    }
    Ok((
        s,
        DesignExtras {
            degree,
            start,
            eps_c,
        },
    ))
}

/// Design a gait for `model` (as `gait design`): options as JSON; returns the gait's TOML text
/// (recording the model relative to the current directory) and `{metrics, violations,
/// status, evaluations}` as JSON.
#[pyfunction]
fn gait_design(py: Python<'_>, model: &str, options: &str) -> PyResult<(String, String)> {
    let (model, options) = (model.to_string(), options.to_string());
    py.allow_threads(|| -> Result<(String, String), String> {
        let mut v: serde_json::Value = serde_json::from_str(&options).map_err(|e| e.to_string())?;
        let contrast = contrast_options(&mut v)?;
        let (settings, DesignExtras { degree, start, eps_c }) = design_settings(&v)?;
        let m = AnyModel::load(&model).map_err(|e| e.to_string())?;
        with_model!(&m, m => {
            let start = match &start {
                None => first_gait(m, degree).map_err(|e| e.to_string())?,
                Some(p) => {
                    let (text, path) = gait_text(p).map_err(|e| e.to_string())?;
                    GaitFile::parse(&text, &path)
                        .and_then(|f| f.to_gait(m, &path))
                        .map_err(|e| e.to_string())?
                }
            };
            if let Some(c) = contrast {
                return design_contrast(m, &model, &options, &start, c, settings, eps_c);
            }
            let r = design(m, &start, &settings).map_err(|e| e.to_string())?;
            let mut file = GaitFile::from_gait(&r.gait);
            if let Some(d) = file.design.as_mut() {
                d.insert("command".into(), format!("hzd_ndob.Gait.design({model:?}, **{options})").into());
                d.insert("degree".into(), (r.gait.degree() as i64).into());
            }
            file.record_model_source(&model, "./gait.toml");
            let closed_loop = hzd_ndob::analysis::poincare::closed_loop_of(m, &r.gait, eps_c)
                .map_err(|e| e.to_string())?;
            let info = serde_json::json!({
                "metrics": r.metrics, "violations": r.violations,
                "status": r.status, "evaluations": r.evaluations,
                "closed_loop": closed_loop,
            });
            Ok((file.to_toml(), info.to_string()))
        })
    })
    .map_err(err)
}

/// The HZD controller and the NDOB as a component (`hzd_ndob::runtime::AnyController`); the
/// Python layer's `hzd_ndob.Controller` subclasses it (its `step` is this one's).
#[pyclass(module = "hzd_ndob._core", subclass)]
struct Controller {
    inner: hzd_ndob::runtime::AnyController,
}

#[pymethods]
impl Controller {
    /// From a model and a gait (names or paths) and the options as JSON text (the keys of
    /// `hzd_ndob::runtime::ControllerOptions`).
    #[new]
    fn new(py: Python<'_>, model: &str, gait: &str, options: &str) -> PyResult<Self> {
        let opts: hzd_ndob::runtime::ControllerOptions =
            serde_json::from_str(options).map_err(|e| err(format!("Controller options: {e}")))?;
        let (model, gait) = (model.to_string(), gait.to_string());
        let inner = py
            .allow_threads(|| hzd_ndob::runtime::AnyController::build(&model, &gait, &opts))
            .map_err(err)?;
        Ok(Controller { inner })
    }

    /// N.
    #[getter]
    fn nq(&self) -> usize {
        self.inner.nq()
    }

    /// One control sample: the N − 1 motor torques (fixed labelling) to apply until the next
    /// call. `q`, `qd`: the N coordinates and rates (float64 numpy vectors go straight
    /// through; anything else is converted and checked); `touchdown`: the swing foot has just
    /// touched down; `foot_speed`, `normal_force`: (first, second) leg, for the hold rule.
    #[pyo3(signature = (t, q, qd, touchdown=None, foot_speed=None, normal_force=None))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        touchdown: Option<&Bound<'py, PyAny>>,
        foot_speed: Option<&Bound<'py, PyAny>>,
        normal_force: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.inner.nq();
        let t: f64 = t
            .extract()
            .map_err(|_| err(format!("t: expected a number of seconds, got {}", repr(t))))?;
        let (q, qd) = (vector(py, "q", q, n)?, vector(py, "qd", qd, n)?);
        let touchdown = match touchdown {
            None => false,
            Some(b) => boolean("touchdown", b)?,
        };
        let pair = |name: &str, x: Option<&Bound<'py, PyAny>>| -> PyResult<Option<[f64; 2]>> {
            x.filter(|x| !x.is_none())
                .map(|x| vector(py, name, x, 2).map(|v| [v[0], v[1]]))
                .transpose()
        };
        let (foot_speed, normal_force) = (
            pair("foot_speed", foot_speed)?,
            pair("normal_force", normal_force)?,
        );
        let mut u = [0.0; 7];
        self.inner
            .step_slices(
                t,
                &q[..n],
                &qd[..n],
                touchdown,
                foot_speed,
                normal_force,
                &mut u[..n - 1],
            )
            .map_err(err)?;
        Ok(PyArray1::from_slice(py, &u[..n - 1]))
    }

    /// What the last call did: (stance, switched, holding, theta, s, dhat, y).
    #[allow(clippy::type_complexity)]
    fn status_tuple(&self) -> (String, bool, bool, f64, f64, Vec<f64>, Vec<f64>) {
        let s = self.inner.status();
        (
            s.stance.name().to_string(),
            s.switched,
            s.holding,
            s.theta,
            s.s,
            s.dhat,
            s.y,
        )
    }

    /// Start afresh with `stance` ("first" or "second") in stance.
    fn reset(&mut self, stance: &str) -> PyResult<()> {
        let leg = leg(stance)?;
        self.inner.reset(leg);
        Ok(())
    }
}

/// The pinned state (fixed labelling) of a floating-base state whose base is `frame`:
/// (q, qd, feet, feet_velocity).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn pinned_from_floating(
    model: &Model,
    frame: &str,
    base: [f64; 3],
    base_rate: [f64; 3],
    joints: Vec<f64>,
    joint_rates: Vec<f64>,
) -> PyResult<(Vec<f64>, Vec<f64>, [[f64; 2]; 2], [[f64; 2]; 2])> {
    let s = hzd_ndob::runtime::Floating {
        base,
        base_rate,
        joints,
        joint_rates,
    };
    with_model!(&model.inner, m => {
        let f = hzd_ndob::runtime::base_frame(m, frame).map_err(err)?;
        let p = hzd_ndob::runtime::pinned_from_floating(m, &mut Data::new(m), f, &s).map_err(err)?;
        let v2 = |v: &[f64]| [v[0], v[1]];
        Ok((
            p.q.as_slice().to_vec(),
            p.qd.as_slice().to_vec(),
            [v2(p.feet[0].as_slice()), v2(p.feet[1].as_slice())],
            [v2(p.feet_velocity[0].as_slice()), v2(p.feet_velocity[1].as_slice())],
        ))
    })
}

/// Two numpy vectors (a pinned state's q and q̇).
type Vectors<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A floating base in the caller's conventions → the pinned state (fixed labelling): the base
/// frame, the sign of its pitch against the model's (angles about −y), and for each model joint
/// `i + 1` the caller's joint `order[i]` times `signs[i]`. Built once; `pinned` is the hot call.
#[pyclass(module = "hzd_ndob._core")]
struct FloatingMap {
    model: AnyModel,
    frame: usize,
    pitch_sign: f64,
    order: Vec<usize>,
    signs: Vec<f64>,
}

#[pymethods]
impl FloatingMap {
    #[new]
    fn new(
        model: &Model,
        frame: &str,
        pitch_sign: f64,
        order: Vec<usize>,
        signs: Vec<f64>,
    ) -> PyResult<Self> {
        let n = model.inner.nq();
        let frame =
            with_model!(&model.inner, m => hzd_ndob::runtime::base_frame(m, frame)).map_err(err)?;
        if pitch_sign.abs() != 1.0 {
            return Err(err(format!("pitch sign {pitch_sign}: expected +1 or -1")));
        }
        let mut seen = vec![false; n - 1];
        if order.len() != n - 1 || signs.len() != n - 1 {
            return Err(err(format!(
                "joints: expected one caller joint and one sign for each of the model's {} joints, got {} and {}",
                n - 1,
                order.len(),
                signs.len()
            )));
        }
        for (&k, &s) in order.iter().zip(&signs) {
            if k >= n - 1 || std::mem::replace(&mut seen[k], true) {
                return Err(err(format!(
                    "joints: the order {order:?} is not a permutation of 0..{}",
                    n - 1
                )));
            }
            if s.abs() != 1.0 {
                return Err(err(format!("signs: {s} is not +1 or -1")));
            }
        }
        Ok(FloatingMap {
            model: model.inner.clone(),
            frame,
            pitch_sign,
            order,
            signs,
        })
    }

    /// `(q, qd)` of the fixed labelling from the caller's base `[x, z, pitch]`, its rates and
    /// the caller's joints and rates (numpy float64 vectors).
    fn pinned<'py>(
        &self,
        py: Python<'py>,
        base: &Bound<'py, PyArray1<f64>>,
        base_rate: &Bound<'py, PyArray1<f64>>,
        joints: &Bound<'py, PyArray1<f64>>,
        joint_rates: &Bound<'py, PyArray1<f64>>,
    ) -> PyResult<Vectors<'py>> {
        let n = self.model.nq();
        let [b, br, j, jr] = [base, base_rate, joints, joint_rates].map(copied);
        let (b, br, j, jr) = (b?, br?, j?, jr?);
        for (what, got, want) in [
            ("base", b.1, 3),
            ("base_rate", br.1, 3),
            ("joints", j.1, n - 1),
            ("joint_rates", jr.1, n - 1),
        ] {
            if got != want {
                return Err(err(format!(
                    "{what}: expected shape ({want},), got ({got},)"
                )));
            }
        }
        let map = |v: &[f64; 7]| -> Vec<f64> {
            self.order
                .iter()
                .zip(&self.signs)
                .map(|(&k, &s)| s * v[k])
                .collect()
        };
        let s = hzd_ndob::runtime::Floating {
            base: [b.0[0], b.0[1], self.pitch_sign * b.0[2]],
            base_rate: [br.0[0], br.0[1], self.pitch_sign * br.0[2]],
            joints: map(&j.0),
            joint_rates: map(&jr.0),
        };
        with_model!(&self.model, m => {
            let p = hzd_ndob::runtime::pinned_from_floating(m, &mut Data::new(m), self.frame, &s)
                .map_err(err)?;
            Ok((
                PyArray1::from_slice(py, p.q.as_slice()),
                PyArray1::from_slice(py, p.qd.as_slice()),
            ))
        })
    }
}

/// The floating-base state (base `frame`) of the model's coordinates `(q, qd)` for the stance
/// leg `stance` ("first" or "second") with that foot at `foot` ([x, z]) and at rest:
/// (base, base_rate, joints, joint_rates).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn floating_from_pinned(
    model: &Model,
    frame: &str,
    stance: &str,
    q: Vec<f64>,
    qd: Vec<f64>,
    foot: [f64; 2],
) -> PyResult<([f64; 3], [f64; 3], Vec<f64>, Vec<f64>)> {
    let n = model.inner.nq();
    check_len("q", &q, n)?;
    check_len("qd", &qd, n)?;
    let leg = leg(stance)?;
    with_model!(&model.inner, m => {
        let f = hzd_ndob::runtime::base_frame(m, frame).map_err(err)?;
        let s = hzd_ndob::runtime::floating_from_pinned(
            m,
            &mut Data::new(m),
            f,
            leg,
            &VecN::from_column_slice(&q),
            &VecN::from_column_slice(&qd),
            nalgebra::Vector2::new(foot[0], foot[1]),
        )
        .map_err(err)?;
        Ok((s.base, s.base_rate, s.joints, s.joint_rates))
    })
}

/// One run of the floating plant (`hzd_ndob::plant::walk`): the controller of `options`
/// (`ControllerOptions` as JSON) on the ground of `ground` (`GroundSpec` as JSON) for
/// `duration` s under the paper's trapezoid of `push` N at the hip, from `(q0, qd0)` (fixed
/// labelling; default the orbit's start). Returns JSON: fell, time, why, steps, distance,
/// speed, max_depth, slip_time, start {q, qd}, step_time, compute_seconds.
#[pyfunction]
#[pyo3(signature = (model, gait, options, ground, duration, push, q0=None, qd0=None))]
#[allow(clippy::too_many_arguments)]
fn floating_walk(
    py: Python<'_>,
    model: &str,
    gait: &str,
    options: &str,
    ground: &str,
    duration: f64,
    push: f64,
    q0: Option<Vec<f64>>,
    qd0: Option<Vec<f64>>,
) -> PyResult<String> {
    let opts: hzd_ndob::runtime::ControllerOptions =
        serde_json::from_str(options).map_err(|e| err(format!("controller options: {e}")))?;
    let spec: hzd_ndob::plant::GroundSpec =
        serde_json::from_str(ground).map_err(|e| err(format!("ground: {e}")))?;
    let (model, gait) = (model.to_string(), gait.to_string());
    py.allow_threads(|| -> Result<String, String> {
        let m = AnyModel::load(&model).map_err(|e| e.to_string())?;
        with_model!(&m, m => {
            let ground = spec.ground(m.mu).map_err(|e| e.to_string())?;
            let (file, path) = hzd_ndob::gait::builtin::load(&gait, &gait).map_err(|e| e.to_string())?;
            let g = file.to_gait(m, &path).map_err(|e| e.to_string())?;
            let zd = hzd_ndob::gait::analyze(m, &g, 0.0).map_err(|e| e.to_string())?;
            let (oq, oqd) = zd.orbit_start();
            let n = oq.len();
            let vec = |name: &str, v: &Option<Vec<f64>>, d: VecN<_>| match v {
                None => Ok(d),
                Some(v) if v.len() == n => Ok(VecN::from_column_slice(v)),
                Some(v) => Err(format!("{name}: expected {n} numbers, got {}", v.len())),
            };
            let q = vec("q0", &q0, oq)?;
            let qd = vec("qd0", &qd0, oqd)?;
            let mut c = opts.build(m, &g).map_err(|e| e.to_string())?;
            let pushes = [hzd_ndob::disturbance::Disturbance::Force {
                frame: m.hip,
                direction: nalgebra::Vector2::new(1.0, 0.0),
                profile: hzd_ndob::disturbance::Profile::paper_push(push),
                onset: hzd_ndob::disturbance::Onset::Time,
            }];
            let e = hzd_ndob::plant::Experiment {
                step_time: zd.step_time,
                duration,
                disturbances: if push == 0.0 { &[] } else { &pushes },
                output_rate: 0.0,
            };
            let t0 = std::time::Instant::now();
            let r = hzd_ndob::plant::walk(m, &mut c, &q, &qd, &ground, &e).map_err(|e| e.to_string())?;
            let speed = if r.time > 0.0 { r.distance / r.time } else { 0.0 };
            Ok(serde_json::json!({
                "fell": r.fell, "time": r.time, "why": r.why, "steps": r.steps,
                "distance": r.distance, "speed": speed, "max_depth": r.max_depth,
                "slip_time": r.slip_time,
                "start": {"q": q.as_slice(), "qd": qd.as_slice()},
                "step_time": zd.step_time,
                "compute_seconds": t0.elapsed().as_secs_f64(),
            })
            .to_string())
        })
    })
    .map_err(err)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add_class::<Model>()?;
    m.add_class::<RunOutput>()?;
    m.add_class::<Controller>()?;
    m.add_class::<FloatingMap>()?;
    m.add_function(wrap_pyfunction!(pinned_from_floating, m)?)?;
    m.add_function(wrap_pyfunction!(floating_from_pinned, m)?)?;
    m.add_function(wrap_pyfunction!(floating_walk, m)?)?;
    m.add_function(wrap_pyfunction!(push_tolerance, m)?)?;
    m.add_function(wrap_pyfunction!(iss_study, m)?)?;
    m.add_function(wrap_pyfunction!(benchmark, m)?)?;
    m.add_function(wrap_pyfunction!(check_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(column_units, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario_text, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_plan, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_rows, m)?)?;
    for f in [
        wrap_pyfunction!(gait_text, m)?,
        wrap_pyfunction!(gait_model, m)?,
        wrap_pyfunction!(gait_for_file, m)?,
        wrap_pyfunction!(gait_analyze, m)?,
        wrap_pyfunction!(gait_design, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
