//! The reports of `hzd-ndob model dynamics|impact --json`, as JSON values: one place that
//! computes them for the CLI and the Python package.

use crate::model::*;
use serde_json::{json, Value};

/// A matrix as rows, for JSON.
pub fn mat<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect()
}

/// A vector as a list, for JSON.
pub fn vecv<const R: usize>(v: &VecN<R>) -> Vec<f64> {
    v.iter().copied().collect()
}

/// A report whose every number is finite, else where the first one is not, in words: JSON has
/// no NaN or infinity, so a number that overflowed (at a state such as q̇ = 1e308) would
/// otherwise be written as `null`. (The impact report's `friction_ratio` is `null` — infinite —
/// where the normal impulse is not positive, which its `problems` say.)
pub fn finite_report(v: Value) -> Result<Value, String> {
    fn first_null(v: &Value, path: &str) -> Option<String> {
        match v {
            Value::Null => Some(path.to_string()),
            Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, x)| first_null(x, &format!("{path}[{i}]"))),
            Value::Object(o) => o.iter().find_map(|(k, x)| {
                first_null(
                    x,
                    &if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    },
                )
            }),
            _ => None,
        }
    }
    let mut checked = v.clone();
    if let Some(o) = checked.as_object_mut() {
        if o.get("friction_ratio").is_some_and(Value::is_null) {
            o.remove("friction_ratio");
        }
    }
    match first_null(&checked, "") {
        None => Ok(v),
        Some(p) => Err(format!(
            "{p} is not a finite number at this state: the dynamics overflow (are q or q̇ far beyond any motion?)"
        )),
    }
}

/// What `hzd-ndob model dynamics --json` reports at `(q, q̇)`: `model, joints, q, qd, M, h, G,
/// B, frames, swing_foot {p, J}, kinetic_energy, potential_energy, com`.
pub fn dynamics_report<const N: usize>(
    m: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Value {
    let (q, qd) = (*q, *qd);
    let mm = *crba(m, data, &q);
    let h = *nonlinear_effects(m, data, &q, &qd);
    let g = *gravity(m, data, &q);
    let ke = kinetic_energy(m, data, &q, &qd);
    let pe = potential_energy(m, data, &q);
    forward_kinematics(m, data, &q);
    let mut frames = serde_json::Map::new();
    for (i, f) in m.frames.iter().enumerate() {
        let p = frame_position(m, data, i);
        frames.insert(f.name.clone(), json!([p[0], p[1]]));
    }
    let p = frame_position(m, data, m.swing_foot);
    let j = frame_jacobian(m, data, m.swing_foot);
    let c = center_of_mass(m, data);
    json!({
        "model": m.name,
        "joints": m.joint_names,
        "q": vecv(&q), "qd": vecv(&qd),
        "M": mat(&mm), "h": vecv(&h), "G": vecv(&g),
        "B": m.actuation_matrix(),
        "frames": frames,
        "swing_foot": {"p": [p[0], p[1]], "J": mat(&j)},
        "kinetic_energy": ke, "potential_energy": pe,
        "com": [c[0], c[1]],
    })
}

/// What `hzd-ndob model impact --json` reports for the impact at `(q⁻, q̇⁻)`: `model, joints, q,
/// qd, qd_post, impulse, friction_ratio, old_stance_foot_velocity, q_plus, qd_plus, problems`
/// (why it is not a valid walking impact, in words; empty if it is).
pub fn impact_report<const N: usize>(
    m: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Result<Value, DynamicsError> {
    let (q, qd) = (*q, *qd);
    let r = impact_map(m, data, &q, &qd)?;
    forward_kinematics(m, data, &q);
    let p = frame_position(m, data, m.swing_foot);
    let mut problems = r.problems();
    if p[1].abs() > 1e-6 {
        problems.push(format!(
            "the swing foot is {:.6} m {} the ground: this state is not on the switching surface",
            p[1].abs(),
            if p[1] > 0.0 { "above" } else { "below" }
        ));
    }
    if p[0] <= 0.0 {
        problems.push(format!(
                    "the swing foot is {:.6} m behind the stance foot: the switching surface needs it ahead (eq. 5)",
                    -p[0]
                ));
    }
    Ok(json!({
        "model": m.name,
        "joints": m.joint_names,
        "q": vecv(&q), "qd": vecv(&qd),
        "qd_post": vecv(&r.qd_post),
        "impulse": [r.impulse[0], r.impulse[1]],
        "friction_ratio": r.friction_ratio,
        "old_stance_foot_velocity": [r.old_stance_foot_velocity[0], r.old_stance_foot_velocity[1]],
        "q_plus": vecv(&r.q_plus),
        "qd_plus": vecv(&r.qd_plus),
        "problems": problems,
    }))
}

/// Why a gait could not be analysed.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The gait (file, invariance, zero dynamics).
    #[error(transparent)]
    Gait(#[from] crate::gait::GaitError),
    /// The controller of the full-order Poincaré map.
    #[error(transparent)]
    Controller(#[from] crate::control::ControlError),
    /// The full-order Poincaré map.
    #[error("full-order Poincaré map: {0}")]
    Poincare(#[from] crate::analysis::poincare::PoincareError),
}

/// What `hzd-ndob gait analyze --json` reports of a gait.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GaitReport {
    /// The gait file.
    pub gait: String,
    /// The model's name.
    pub model: String,
    /// Hybrid-invariance defect of the file as written.
    pub invariance_defect: f64,
    /// θ⁺.
    pub theta_plus: f64,
    /// θ⁻.
    pub theta_minus: f64,
    /// δ² of the zero dynamics (the restricted Poincaré map's eigenvalue).
    pub delta2_zero: f64,
    /// V_zero(θ⁻), J.
    pub v_zero_minus: f64,
    /// ζ*, J.
    pub zeta_star: f64,
    /// Whether the zero dynamics have a periodic orbit.
    pub orbit_exists: bool,
    /// Step time, s.
    pub step_time: f64,
    /// Step length, m.
    pub step_length: f64,
    /// Average speed, m/s.
    pub speed: f64,
    /// Orbit metrics (torques, ground reaction, clearance, cost).
    pub metrics: crate::gait::metrics::GaitMetrics,
    /// δ²_zero again, by its name in the theory.
    pub restricted_poincare_eigenvalue: f64,
    /// Eigenvalues `[re, im]` of the full-order Poincaré map (none if not computed).
    pub full_order_poincare_eigenvalues: Option<Vec<[f64; 2]>>,
    /// Their spectral radius.
    #[serde(skip)]
    pub spectral_radius: Option<f64>,
    /// ε_c of the full-order map, s.
    pub full_order_eps_c: f64,
    /// Whether the closed loop is stable at that ε_c (spectral radius < 1; none if not
    /// computed).
    pub closed_loop_stable: Option<bool>,
    /// When it is not: the largest ε_c below at which it is, s (bisected to 2 %; none if none
    /// down to 1/64 of it).
    pub stable_eps_c_below: Option<f64>,
    /// Proposition 6 numerically: the extended orbit of the robot and the hybrid NDOB (its
    /// estimate in the full-order map) at the report's ε and ε_c, and the stable range of ε
    /// (none if the full-order map was not computed).
    pub observer_stability: Option<crate::analysis::extended::ObserverStability>,
    /// Largest sustained backward hip push with a periodic orbit, N.
    #[serde(rename = "sustained_push_backward_N")]
    pub sustained_push_backward: f64,
    /// Largest sustained forward hip push with a periodic orbit, N (∞: none).
    #[serde(rename = "sustained_push_forward_N")]
    pub sustained_push_forward: f64,
    /// Largest sustained backward hip push whose orbit the ground carries (normal force,
    /// friction, impact, lift-off; μ of the model), and the constraint that limits it.
    pub ground_limit_backward: crate::gait::sustained::GroundLimit,
    /// The same forward.
    pub ground_limit_forward: crate::gait::sustained::GroundLimit,
    /// The design settings' constraints it violates, in words.
    pub violations: Vec<String>,
}

/// What a gait report's full-order Poincaré maps are taken at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapSettings {
    /// The controller's time constant ε_c, s.
    pub eps_c: f64,
    /// The hybrid NDOB's ε (the extended map), s.
    pub eps: f64,
    /// Its jump map.
    pub jump: crate::observer::JumpMap,
    /// Compute the maps at all (they simulate 4N+1 and about 6N+2 steps per setting).
    pub poincare: bool,
}

impl Default for MapSettings {
    /// The paper's: ε_c = ε = 0.1 s, its jump map (29), the maps computed.
    fn default() -> Self {
        MapSettings {
            eps_c: 0.1,
            eps: 0.1,
            jump: crate::observer::JumpMap::Paper,
            poincare: true,
        }
    }
}

/// Analyse the gait of `file` (at `path`) on `m`: checked against the settings it was designed
/// with (defaults where it does not say), with the full-order Poincaré maps of the robot and of
/// the robot with the hybrid NDOB at `maps` when `maps.poincare`.
pub fn gait_report<const N: usize>(
    m: &Model<N>,
    file: &crate::gait::GaitFile,
    path: &str,
    maps: MapSettings,
) -> Result<GaitReport, ReportError> {
    let MapSettings {
        eps_c,
        eps,
        jump,
        poincare,
    } = maps;
    use crate::analysis::poincare::{analyze_poincare, orbit_state};
    use crate::gait::design::{check, sustained_push_limit, DesignSettings};
    let g0 = file.to_gait_unchecked(m, path)?;
    let defect = crate::gait::invariance_defect(m, &g0)?;
    let gait = file.to_gait(m, path)?;
    let zd = crate::gait::analyze(m, &gait, 0.0)?;
    let d = gait.design.clone().unwrap_or_default();
    let num = |k: &str, dflt: f64| {
        d.get(k)
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
            .unwrap_or(dflt)
    };
    let base = DesignSettings::default();
    let settings = DesignSettings {
        speed: num("speed", zd.speed),
        mid_clearance: num("mid_clearance", base.mid_clearance),
        require_clearance: d
            .get("require_clearance")
            .and_then(|v| v.as_bool())
            .unwrap_or(true),
        knee_margin: num("knee_margin", base.knee_margin),
        // `min_sustained_push = F` (files from before the range) is the range [−|F|, 0].
        sustained_push: d
            .get("sustained_push")
            .and_then(|v| v.as_array())
            .and_then(|a| match a[..] {
                [ref b, ref f] => Some([b.as_float()?, f.as_float()?]),
                _ => None,
            })
            .or_else(|| {
                let f = d.get("min_sustained_push")?;
                let f = f.as_float().or(f.as_integer().map(|i| i as f64))?;
                Some([-f.abs(), 0.0])
            }),
        friction_fraction: num("friction_fraction", base.friction_fraction),
        ..base
    };
    let (metrics, violations) = check(m, &gait, &settings)?;
    let back = sustained_push_limit(m, &gait, -1.0, 0.01)?;
    let fwd = sustained_push_limit(m, &gait, 1.0, 0.01)?;
    let ground_back = crate::gait::sustained::ground_limit(m, &gait, -1.0, 0.01)?;
    let ground_fwd = crate::gait::sustained::ground_limit(m, &gait, 1.0, 0.01)?;
    let map = if !poincare || !zd.exists {
        None
    } else {
        let ctrl = crate::control::Controller::from_time_constant(eps_c)?;
        Some(analyze_poincare(
            m,
            &gait,
            &ctrl,
            &orbit_state(&zd),
            zd.step_time,
        )?)
    };
    let stable = map.as_ref().map(|p| p.spectral_radius() < 1.0);
    let observer_stability = (poincare && zd.exists)
        .then(|| crate::analysis::extended::observer_stability(m, &gait, &zd, eps, jump, eps_c));
    Ok(GaitReport {
        gait: path.to_string(),
        model: m.name.clone(),
        invariance_defect: defect,
        theta_plus: gait.theta_plus,
        theta_minus: gait.theta_minus,
        delta2_zero: zd.delta2,
        v_zero_minus: zd.v_minus,
        zeta_star: zd.zeta_star,
        orbit_exists: zd.exists,
        step_time: zd.step_time,
        step_length: zd.step_length,
        speed: zd.speed,
        metrics,
        restricted_poincare_eigenvalue: zd.delta2,
        full_order_poincare_eigenvalues: map
            .as_ref()
            .map(|p| p.eigenvalues.iter().map(|e| [e.re, e.im]).collect()),
        spectral_radius: map.as_ref().map(|p| p.spectral_radius()),
        full_order_eps_c: eps_c,
        closed_loop_stable: stable,
        stable_eps_c_below: match stable {
            Some(false) => crate::analysis::poincare::stable_eps_c_limit(m, &gait, &zd, eps_c),
            _ => None,
        },
        observer_stability,
        sustained_push_backward: back,
        sustained_push_forward: fwd,
        ground_limit_backward: ground_back,
        ground_limit_forward: ground_fwd,
        violations,
    })
}
