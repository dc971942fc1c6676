//! The robot: an immutable planar biped description ([`Model`]) and the per-step
//! scratch space its algorithms write into ([`Data`]), as in Pinocchio.
//!
//! Conventions: the model is rooted at the stance foot (an unactuated pivot, joint 0),
//! followed by the N−1 actuated joints, so `B = [0; I]`. Positions are `(x, z)`
//! relative to the stance foot, x forward, z up; planar angles are counter-clockwise
//! from x towards z. Joint coordinates are the URDF joint positions.

pub mod builtin;
mod dynamics;
mod error;
mod impact;
pub mod reroot;
mod roles;
pub mod spec;
mod trig;
pub mod urdf_scan;

pub use dynamics::*;
pub use error::ModelError;
pub use impact::{impact_map, impact_matrix, relabel, ImpactResult};
pub use spec::{
    Description, FrameRef, ModelSpec, RotorInertiaSource, Touchdown, PHASE_TOUCHDOWN_TOLERANCE,
};

use nalgebra::{SMatrix, SVector, Vector2};
use std::path::Path;

/// N×N matrix.
pub type MatN<const N: usize> = SMatrix<f64, N, N>;
/// N-vector.
pub type VecN<const N: usize> = SVector<f64, N>;

/// A point (with orientation) rigidly attached to a body: every URDF link is a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Its name.
    pub name: String,
    /// The body it is fixed on.
    pub body: usize,
    /// Its position in the body frame, m.
    pub offset: Vector2<f64>,
    /// Its angle to the body frame, rad.
    pub angle: f64,
}

/// Immutable description of a planar biped with `N` joints (N−1 actuated).
#[derive(Debug, Clone, PartialEq)]
pub struct Model<const N: usize> {
    /// Its name.
    pub name: String,
    /// URDF joint names in model order (joint 0 is the stance-foot pivot).
    pub joint_names: Vec<String>,
    /// URDF link moved by each joint.
    pub link_names: Vec<String>,
    /// Parent body of each body (`usize::MAX` for the pivot body).
    pub parent: [usize; N],
    /// Joint position in the parent frame.
    pub offset: [Vector2<f64>; N],
    /// Each joint's angle offset at q = 0, rad.
    pub angle0: [f64; N],
    /// Each joint's axis direction (±1 about +y).
    pub sign: [f64; N],
    /// Each body's mass, kg.
    pub mass: [f64; N],
    /// Centre of mass in the body frame.
    pub com: [Vector2<f64>; N],
    /// Inertia about the centre of mass (plane normal), kg·m².
    pub inertia: [f64; N],
    /// `ancestor[i][j]`: joint j lies on the path from the pivot to body i (j ≤ i).
    pub ancestor: [[bool; N]; N],
    /// The robot's mass, kg.
    pub total_mass: f64,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Friction coefficient of the ground.
    pub mu: f64,
    /// Reflected rotor inertia added to each joint's diagonal of M, kg·m² (0 for the pivot).
    pub rotor_inertia: [f64; N],
    /// Where the rotor inertia came from.
    pub rotor_inertia_source: spec::RotorInertiaSource,
    /// What each coordinate is, in words (relative to the URDF).
    pub coordinates: Vec<String>,
    /// What of the URDF the model leaves out, in words ([`ModelSpec::ignored`]).
    pub ignored: Vec<String>,
    /// Torque limits of the actuated joints, N·m (length N−1).
    pub torque_limit: Vec<f64>,
    /// Every frame (URDF link).
    pub frames: Vec<Frame>,
    /// The swing-foot frame.
    pub swing_foot: usize,
    /// The hip frame.
    pub hip: usize,
    /// The torso frame watched by fall detection.
    pub torso: Option<usize>,
    /// Leg-swap body permutation (new body b is physically old body `mirror[b]`).
    pub mirror: [usize; N],
    /// Relabelling `q⁺ = R q⁻ + c`, `q̇⁺ = R q̇⁻`.
    pub relabel_matrix: MatN<N>,
    /// `c` of the relabelling.
    pub relabel_offset: VecN<N>,
    /// What ends a step.
    pub touchdown: Touchdown,
}

/// Factors on one link's parameters (1 = as modelled): see [`Model::with_scaled_link`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkScale {
    /// Mass factor.
    pub mass: f64,
    /// Inertia factor.
    pub inertia: f64,
    /// Length factor.
    pub length: f64,
}

impl LinkScale {
    /// The first factor out of range, as `(name, value, rule)`: mass and inertia must be
    /// finite and ≥ 0, length finite and > 0.
    pub fn invalid_factor(&self) -> Option<(&'static str, f64, &'static str)> {
        [
            ("mass", self.mass, "≥ 0"),
            ("inertia", self.inertia, "≥ 0"),
            ("length", self.length, "> 0"),
        ]
        .into_iter()
        .find(|&(what, v, _)| {
            let ok = if what == "length" { v > 0.0 } else { v >= 0.0 };
            !(v.is_finite() && ok)
        })
    }
}

impl Default for LinkScale {
    fn default() -> Self {
        LinkScale {
            mass: 1.0,
            inertia: 1.0,
            length: 1.0,
        }
    }
}

/// Sentinel parent of the pivot body.
pub const ROOT: usize = usize::MAX;

impl<const N: usize> Model<N> {
    /// Build from a validated spec; fails if the spec does not have N joints or M(q) is singular.
    pub fn from_spec(spec: &ModelSpec) -> Result<Self, ModelError> {
        if spec.bodies.len() != N {
            return Err(ModelError::Invalid(format!(
                "model '{}' has {} joints, not {}",
                spec.name,
                spec.bodies.len(),
                N
            )));
        }
        let b = &spec.bodies;
        let mut ancestor = [[false; N]; N];
        for (i, row) in ancestor.iter_mut().enumerate() {
            let mut j = Some(i);
            while let Some(x) = j {
                row[x] = true;
                j = b[x].parent;
            }
        }
        let model = Model {
            name: spec.name.clone(),
            joint_names: b.iter().map(|x| x.joint.clone()).collect(),
            link_names: b.iter().map(|x| x.link.clone()).collect(),
            parent: std::array::from_fn(|i| b[i].parent.unwrap_or(ROOT)),
            offset: std::array::from_fn(|i| Vector2::new(b[i].offset[0], b[i].offset[1])),
            angle0: std::array::from_fn(|i| b[i].angle0),
            sign: std::array::from_fn(|i| b[i].sign),
            mass: std::array::from_fn(|i| b[i].mass),
            com: std::array::from_fn(|i| Vector2::new(b[i].com[0], b[i].com[1])),
            inertia: std::array::from_fn(|i| b[i].inertia),
            ancestor,
            total_mass: b.iter().map(|x| x.mass).sum(),
            gravity: spec.gravity,
            mu: spec.mu,
            rotor_inertia: std::array::from_fn(|i| {
                if i == 0 {
                    0.0
                } else {
                    spec.rotor_inertia[i - 1]
                }
            }),
            rotor_inertia_source: spec.rotor_inertia_source,
            coordinates: spec.coordinates.clone(),
            ignored: spec.ignored.clone(),
            torque_limit: spec.torque_limit.clone(),
            frames: spec
                .frames
                .iter()
                .map(|f| Frame {
                    name: f.name.clone(),
                    body: f.body,
                    offset: Vector2::new(f.offset[0], f.offset[1]),
                    angle: f.angle,
                })
                .collect(),
            swing_foot: spec.swing_foot,
            hip: spec.hip,
            torso: spec.torso,
            mirror: std::array::from_fn(|i| spec.mirror[i]),
            relabel_matrix: MatN::<N>::from_fn(|i, j| spec.relabel_matrix[i][j]),
            relabel_offset: VecN::<N>::from_fn(|i, _| spec.relabel_offset[i]),
            touchdown: spec.touchdown,
        };
        model.check_mass_matrix()?;
        Ok(model)
    }

    /// Reject models whose M(q) is singular (a joint that moves no mass or inertia).
    fn check_mass_matrix(&self) -> Result<(), ModelError> {
        let mut data = Data::new(self);
        for k in 0..3 {
            let q = VecN::<N>::from_fn(|i, _| 0.3 * k as f64 * (1.0 + i as f64).sin());
            let m = *crba(self, &mut data, &q);
            let scale = m.diagonal().amax().max(1e-300);
            let ok = m.cholesky().map(|c| {
                let d = c.l_dirty().diagonal();
                d.iter().all(|x| x * x > 1e-12 * scale)
            });
            if ok != Some(true) {
                let mut hint = String::new();
                for i in 0..N {
                    let moved: f64 = (0..N)
                        .filter(|&b| self.ancestor[b][i])
                        .map(|b| self.mass[b] + self.inertia[b])
                        .sum();
                    if moved == 0.0 {
                        hint =
                            format!(": joint '{}' moves no mass or inertia", self.joint_names[i]);
                        break;
                    }
                }
                return Err(ModelError::SingularMass {
                    q: q.iter().copied().collect(),
                    hint,
                });
            }
        }
        Ok(())
    }

    /// The actuation matrix `B = [0; I]` (N × N−1), row by row.
    pub fn actuation_matrix(&self) -> Vec<Vec<f64>> {
        (0..N)
            .map(|i| {
                (0..N - 1)
                    .map(|j| if i == j + 1 { 1.0 } else { 0.0 })
                    .collect()
            })
            .collect()
    }

    /// Generalised force `B u` of the N−1 motor torques `u`.
    pub fn actuation(&self, u: &[f64]) -> VecN<N> {
        assert_eq!(u.len(), N - 1, "one torque per actuated joint");
        VecN::<N>::from_fn(|i, _| if i == 0 { 0.0 } else { u[i - 1] })
    }

    /// This model with link `body`'s parameters scaled: mass × `s.mass`, inertia about the
    /// centre of mass × `s.inertia`, and its geometry × `s.length` (centre of mass, the joints
    /// of its child links and the frames on it). A plant that differs from the controller's
    /// model ("model mismatch") is made this way.
    pub fn with_scaled_link(&self, body: usize, s: &LinkScale) -> Result<Self, ModelError> {
        let name = self.link_names.get(body).cloned().unwrap_or_default();
        if let Some((what, v, rule)) = s.invalid_factor() {
            return Err(ModelError::Invalid(format!(
                "link '{name}': the {what} factor {v} must be a finite number {rule}"
            )));
        }
        if body >= N {
            return Err(ModelError::Invalid(format!(
                "{} has no body {body} (it has {N})",
                self.name
            )));
        }
        let mut m = self.clone();
        m.mass[body] *= s.mass;
        m.inertia[body] *= s.inertia;
        m.com[body] *= s.length;
        for j in 0..N {
            if m.parent[j] == body {
                m.offset[j] *= s.length;
            }
        }
        for f in m.frames.iter_mut().filter(|f| f.body == body) {
            f.offset *= s.length;
        }
        m.total_mass = m.mass.iter().sum();
        if m.total_mass <= 0.0 {
            return Err(ModelError::NonPositiveMass(m.total_mass));
        }
        m.check_mass_matrix()?;
        Ok(m)
    }

    /// Index of a frame by name.
    pub fn frame_id(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// Names of all frames, comma separated (for error messages).
    pub fn frame_list(&self) -> String {
        self.frames
            .iter()
            .map(|f| f.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A model of any supported size, for code that learns N at run time (CLI, files).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one model per program: size is irrelevant
pub enum AnyModel {
    /// Two joints.
    N2(Model<2>),
    /// Three joints.
    N3(Model<3>),
    /// Four joints.
    N4(Model<4>),
    /// Five joints.
    N5(Model<5>),
    /// Six joints.
    N6(Model<6>),
    /// Seven joints.
    N7(Model<7>),
}

/// Run `$body` with `$m` bound to the concrete `Model<N>` inside an [`AnyModel`].
#[macro_export]
macro_rules! with_model {
    ($any:expr, $m:ident => $body:expr) => {
        match $any {
            $crate::model::AnyModel::N2($m) => $body,
            $crate::model::AnyModel::N3($m) => $body,
            $crate::model::AnyModel::N4($m) => $body,
            $crate::model::AnyModel::N5($m) => $body,
            $crate::model::AnyModel::N6($m) => $body,
            $crate::model::AnyModel::N7($m) => $body,
        }
    };
}

impl AnyModel {
    /// The model as a `Model<N>`, if it has `N` joints.
    pub fn get<const N: usize>(&self) -> Option<&Model<N>> {
        with_model!(self, m => (m as &dyn std::any::Any).downcast_ref::<Model<N>>())
    }

    /// Build from a validated spec.
    pub fn from_spec(spec: &ModelSpec) -> Result<Self, ModelError> {
        Ok(match spec.bodies.len() {
            2 => AnyModel::N2(Model::from_spec(spec)?),
            3 => AnyModel::N3(Model::from_spec(spec)?),
            4 => AnyModel::N4(Model::from_spec(spec)?),
            5 => AnyModel::N5(Model::from_spec(spec)?),
            6 => AnyModel::N6(Model::from_spec(spec)?),
            7 => AnyModel::N7(Model::from_spec(spec)?),
            n => return Err(ModelError::UnsupportedSize(n)),
        })
    }

    /// Load a built-in model by name (`rabbit`, `three-link`) or a `.urdf`/`.toml` file.
    pub fn load(name_or_path: &str) -> Result<Self, ModelError> {
        let spec = if let Some(spec) = builtin::spec(name_or_path) {
            spec?
        } else {
            let p = Path::new(name_or_path);
            if !p.exists() {
                return Err(if p.extension().is_some() {
                    ModelError::Io {
                        path: name_or_path.to_string(),
                        reason: "no such file".into(),
                    }
                } else {
                    ModelError::UnknownModel(name_or_path.to_string())
                });
            }
            spec::load_path(p)?
        };
        Self::from_spec(&spec)
    }

    /// Number of joints.
    pub fn nq(&self) -> usize {
        with_model!(self, m => m.joint_names.len())
    }

    /// The model's name.
    pub fn name(&self) -> &str {
        with_model!(self, m => &m.name)
    }
}
