//! The planar floating-base dynamics of a model: the robot free in the plane, as it is on real
//! ground between and during contacts (issue 29). Coordinates `(p, q)`: `p` the world position
//! of the first leg's pivot (its foot point), `q` the model's N coordinates in the fixed
//! labelling (`q[0]` that leg's absolute angle, the base's pitch) — N + 2 in all. A point of
//! body i is at `p + r_i(q)`, `r_i` its pinned position less the pivot's, so its velocity is
//! `ṗ + J_i(q) q̇` with the pinned model's Jacobian; the first foot's Jacobian in `q` is zero.
//!
//! With the Lagrangian `½ m|ṗ|² + m ṗ·J_c q̇ + ½ q̇ᵀ M q̇ − m g (p_z + c_z(q))` (`m` the mass,
//! `J_c` the pinned centre-of-mass Jacobian) the equations of motion are
//!
//! ```text
//! m p̈ + m J_c q̈ + m J̇_c q̇ + m g e_z = F               (F: the external forces' sum)
//! m J_cᵀ p̈ + M q̈ + h(q, q̇)         = τ + Σ_k J_kᵀ λ_k   (λ_k: the force at point k)
//! ```
//!
//! (the cross terms `J̇_cᵀ ṗ` and `∂(ṗᵀ J_c q̇)/∂q` cancel, `J_c` being a gradient). Eliminating
//! `p̈` leaves the shape dynamics with the Schur complement `M̃ = M − m J_cᵀ J_c` (positive
//! definite as the full mass matrix is), in which gravity cancels (`G = m g J_cᵀ e_z`): in flight
//! the shape moves as if weightless and the centre of mass falls freely. Fixed-size N×N algebra
//! only, allocation-free. (The elimination of the base's translation is the standard one of
//! floating-base dynamics: Featherstone, *Rigid Body Dynamics Algorithms*, 2008, §9.3; Wieber,
//! "Holonomy and nonholonomy in the dynamics of articulated motion", 2006.)

use super::*;
use crate::model::{MatN, Model, VecN};
use nalgebra::{SMatrix, Vector2};

/// A floating-base state: the first leg's foot point `p` (world, m) and rate, and the model's
/// coordinates `q` (fixed labelling) and rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatingState<const N: usize> {
    /// World `[x, z]` of the first leg's pivot (its foot point), m.
    pub p: Vector2<f64>,
    /// Its velocity, m/s.
    pub pd: Vector2<f64>,
    /// The model's coordinates in the fixed labelling, rad.
    pub q: VecN<N>,
    /// Their rates, rad/s.
    pub qd: VecN<N>,
}

/// The accelerations of a floating-base state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatingAcceleration<const N: usize> {
    /// `p̈`, m/s².
    pub pdd: Vector2<f64>,
    /// `q̈`, rad/s².
    pub qdd: VecN<N>,
}

/// The external forces on a floating robot: the generalised force on `q` and the world
/// forces, each at a point of a body, that act besides it (borrowed: no allocation per call).
#[derive(Debug, Clone, PartialEq)]
pub struct FloatingForces<'a, const N: usize> {
    /// On the coordinates `q` (motor torques `B u`, a generalised disturbance), N·m.
    pub tau: VecN<N>,
    /// World forces `[F_x, F_z]` (N), each with its body and its world point less `p` (the
    /// point's `r(q)`, as [`FloatingPoint::at`] gives it).
    pub points: &'a [(FloatingPoint, Vector2<f64>)],
}

/// A point fixed on a body, located relative to the first foot's pivot (its `r(q)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatingPoint {
    /// The body.
    pub body: usize,
    /// `r`: the point's world position less `p` (after kinematics), m.
    pub r: Vector2<f64>,
}

impl FloatingPoint {
    /// The frame `frame`'s origin (after kinematics of `q`).
    pub fn at<const N: usize>(model: &Model<N>, data: &Data<N>, frame: usize) -> Self {
        FloatingPoint {
            body: model.frames[frame].body,
            r: frame_position(model, data, frame) - data.origin[0],
        }
    }
}

/// The world position of `point` of state `s` (after kinematics of `s.q`).
pub fn floating_point_position<const N: usize>(
    s: &FloatingState<N>,
    point: &FloatingPoint,
) -> Vector2<f64> {
    s.p + point.r
}

/// The world velocity of `point` (after kinematics of `s.q`): `ṗ + J q̇`.
pub fn floating_point_velocity<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    s: &FloatingState<N>,
    point: &FloatingPoint,
) -> Vector2<f64> {
    let j = point_jacobian(model, data, point.body, &(point.r + data.origin[0]));
    s.pd + j * s.qd
}

/// Forward dynamics of the floating robot under `forces` (see the module for the equations):
/// `q̈` from `M̃ q̈ = τ + Σ J_kᵀ λ_k − J_cᵀ F + m J_cᵀ (g e_z + J̇_c q̇) − h`, then
/// `p̈ = F/m − g e_z − J_c q̈ − J̇_c q̇`. Leaves the kinematics of `s.q` in `data`.
pub fn floating_forward_dynamics<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    s: &FloatingState<N>,
    forces: &FloatingForces<'_, N>,
) -> Result<FloatingAcceleration<N>, DynamicsError> {
    forward_kinematics(model, data, &s.q);
    floating_forward_dynamics_after_kinematics(model, data, s, forces)
}

/// [`floating_forward_dynamics`] when `data` already holds the kinematics of `s.q` (a caller
/// that needed them to place its forces), without its first pass.
pub fn floating_forward_dynamics_after_kinematics<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    s: &FloatingState<N>,
    forces: &FloatingForces<'_, N>,
) -> Result<FloatingAcceleration<N>, DynamicsError> {
    floating_forward_dynamics_factored(model, data, s, forces).map(|(a, _)| a)
}

/// [`floating_forward_dynamics_after_kinematics`], returning with the accelerations the
/// factored inverse inertia of the state ([`FloatingInertia`]): what a contact solver needs to
/// add the forces it computes from the accelerations without them. Leaves the kinematics,
/// velocities, `M` and `h` of the state in `data`.
pub fn floating_forward_dynamics_factored<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    s: &FloatingState<N>,
    forces: &FloatingForces<'_, N>,
) -> Result<(FloatingAcceleration<N>, FloatingInertia<N>), DynamicsError> {
    crba_after_kinematics(model, data);
    nonlinear_effects_after_kinematics(model, data, &s.qd);
    forward_velocity(model, data, &s.qd);
    let m = model.total_mass;
    let jc = com_jacobian(model, data);
    let jc_dot_qd = com_jdot_qd(model, data, &s.qd);
    let mut rhs = forces.tau - data.h;
    let mut total = Vector2::zeros();
    for (pt, f) in forces.points {
        let j = point_jacobian(model, data, pt.body, &(pt.r + data.origin[0]));
        rhs += j.transpose() * f;
        total += f;
    }
    let ge = Vector2::new(0.0, model.gravity);
    rhs += jc.transpose() * (m * (ge + jc_dot_qd) - total);
    let m_tilde: MatN<N> = data.m - (jc.transpose() * jc) * m;
    let mut l = MatN::<N>::zeros();
    if !cholesky_in_place(&m_tilde, &mut l) {
        return Err(DynamicsError::NotPositiveDefinite);
    }
    let mut qdd = rhs;
    cholesky_solve(&l, &mut qdd);
    let pdd = total / m - ge - jc * qdd - jc_dot_qd;
    if !(qdd.iter().all(|x| x.is_finite()) && pdd.iter().all(|x| x.is_finite())) {
        return Err(DynamicsError::NotFinite);
    }
    Ok((
        FloatingAcceleration { pdd, qdd },
        FloatingInertia { l, jc, mass: m },
    ))
}

/// The floating robot's inverse inertia at one configuration, factored: how its accelerations
/// answer world forces at points (linear in them, velocity terms apart). A force `f` at a point
/// with Jacobian `J` (2×N, [`point_jacobian`]) changes `q̈` by `M̃⁻¹ (J − J_c)ᵀ f` and `p̈` by
/// `f/m − J_c Δq̈` — the last rows of the equations in the module's comment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatingInertia<const N: usize> {
    /// The Cholesky factor of `M̃ = M − m J_cᵀ J_c`.
    l: MatN<N>,
    /// The pinned centre-of-mass Jacobian.
    jc: SMatrix<f64, 2, N>,
    /// The total mass.
    mass: f64,
}

impl<const N: usize> FloatingInertia<N> {
    /// The change of the accelerations from the world force `f` at a point with Jacobian `j`.
    pub fn response(&self, j: &SMatrix<f64, 2, N>, f: &Vector2<f64>) -> FloatingAcceleration<N> {
        let mut qdd = (j - self.jc).transpose() * f;
        cholesky_solve(&self.l, &mut qdd);
        FloatingAcceleration {
            pdd: f / self.mass - self.jc * qdd,
            qdd,
        }
    }

    /// The operational-space inverse inertia `Λ_ab` (2×2, m/(N·s²)) between two points: the
    /// world acceleration of point `a` per unit world force at point `b`,
    /// `I/m + (J_a − J_c) M̃⁻¹ (J_b − J_c)ᵀ` (symmetric in `a`, `b`; positive definite for
    /// `a = b`). Khatib's Λ⁻¹ ("A unified approach for motion and force control of robot
    /// manipulators", IEEE J. Robot. Autom. 3(1), 1987) for the floating robot.
    pub fn point_inverse_inertia(
        &self,
        ja: &SMatrix<f64, 2, N>,
        jb: &SMatrix<f64, 2, N>,
    ) -> nalgebra::Matrix2<f64> {
        self.point_inverse_inertia_with(ja, &self.mobility(jb))
    }

    /// `M̃⁻¹ (J − J_c)ᵀ` (N×2): the shape's acceleration per unit world force at the point of
    /// Jacobian `j` — solved once per point, then shared by every `Λ_ab` it enters.
    pub fn mobility(&self, j: &SMatrix<f64, 2, N>) -> SMatrix<f64, N, 2> {
        let mut x: SMatrix<f64, N, 2> = (j - self.jc).transpose();
        for c in 0..2 {
            let mut col: VecN<N> = x.column(c).into_owned();
            cholesky_solve(&self.l, &mut col);
            x.set_column(c, &col);
        }
        x
    }

    /// [`Self::point_inverse_inertia`] from `J_a` and the [`Self::mobility`] of point `b`.
    pub fn point_inverse_inertia_with(
        &self,
        ja: &SMatrix<f64, 2, N>,
        xb: &SMatrix<f64, N, 2>,
    ) -> nalgebra::Matrix2<f64> {
        nalgebra::Matrix2::identity() / self.mass + (ja - self.jc) * xb
    }

    /// The change of the accelerations from a generalised force `tau` on `q` (motor torques):
    /// `Δq̈ = M̃⁻¹ τ`, `Δp̈ = −J_c Δq̈`.
    pub fn torque_response(&self, tau: &VecN<N>) -> FloatingAcceleration<N> {
        let mut qdd = *tau;
        cholesky_solve(&self.l, &mut qdd);
        FloatingAcceleration {
            pdd: -(self.jc * qdd),
            qdd,
        }
    }

    /// The total mass, kg.
    pub fn mass(&self) -> f64 {
        self.mass
    }
}

/// The floating robot's kinetic energy `½ m|ṗ|² + m ṗ·J_c q̇ + ½ q̇ᵀ M q̇` (from CRBA and the
/// centre-of-mass Jacobian; leaves the kinematics of `s.q` in `data`).
pub fn floating_kinetic_energy<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    s: &FloatingState<N>,
) -> f64 {
    crba(model, data, &s.q);
    let jc: SMatrix<f64, 2, N> = com_jacobian(model, data);
    let m = model.total_mass;
    0.5 * m * s.pd.norm_squared() + m * s.pd.dot(&(jc * s.qd)) + 0.5 * s.qd.dot(&(data.m * s.qd))
}

/// The floating robot's potential energy `m g z_com` (zero at the ground, z = 0; leaves the
/// kinematics of `s.q` in `data`).
pub fn floating_potential_energy<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    s: &FloatingState<N>,
) -> f64 {
    forward_kinematics(model, data, &s.q);
    let c = center_of_mass(model, data) - data.origin[0] + s.p;
    model.total_mass * model.gravity * c[1]
}

/// The robot's centre of mass in the world, and its angular momentum about it (kg·m²/s, in the
/// sense in which the model's angles grow: counterclockwise with x forward and z up), from the bodies' own inertias and the
/// motions of their centres — independent of the equations above, for checking them (without
/// rotor inertia, which the reflected-inertia model adds to the energy alone). Leaves the
/// kinematics of `s.q` in `data`.
pub fn floating_momentum<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    s: &FloatingState<N>,
) -> (Vector2<f64>, f64) {
    forward_kinematics(model, data, &s.q);
    let c = center_of_mass(model, data) - data.origin[0] + s.p;
    let mut h = 0.0;
    for i in 0..N {
        let omega: f64 = (0..=i)
            .filter(|&k| model.ancestor[i][k])
            .map(|k| model.sign[k] * s.qd[k])
            .sum();
        let j = point_jacobian(model, data, i, &data.com[i]);
        let v = s.pd + j * s.qd;
        let r = data.com[i] - data.origin[0] + s.p - c;
        // The planar r × v, in the sense of the angles (a point turning at ω about o moves at
        // ω (o − p)^⊥ with ⊥ = (−z, x): `perp` of the kinematics).
        h += model.inertia[i] * omega + model.mass[i] * (r[0] * v[1] - r[1] * v[0]);
    }
    (c, h)
}
