//! Planar rigid-body algorithms in world-frame spatial vectors.
//!
//! A planar motion vector is `[ω, vx, vz]` (angular rate and the velocity of the body
//! point at the world origin), a force vector `[n, fx, fz]` (moment about the world
//! origin and force). Every function writes into a [`Data`] and allocates nothing.

use super::{MatN, Model, VecN, ROOT};
use nalgebra::{SMatrix, Vector2, Vector3};
use thiserror::Error;

/// Failures of the numerical algorithms (not of the model).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DynamicsError {
    #[error("the mass matrix is not positive definite at this state (NaN or an invalid state?)")]
    NotPositiveDefinite,
    #[error("the impact matrix is singular at this state")]
    SingularImpact,
}

/// World-frame planar spatial inertia about the world origin: mass, first moment `m c`,
/// and rotational inertia about the origin `I_c + m |c|²`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inertia2 {
    pub m: f64,
    pub hx: f64,
    pub hz: f64,
    pub io: f64,
}

impl Inertia2 {
    /// `I v` for a motion vector `v`.
    #[inline(always)]
    pub fn apply(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.io * v[0] - self.hz * v[1] + self.hx * v[2],
            -self.hz * v[0] + self.m * v[1],
            self.hx * v[0] + self.m * v[2],
        )
    }
    #[inline(always)]
    fn add(&mut self, o: &Inertia2) {
        self.m += o.m;
        self.hx += o.hx;
        self.hz += o.hz;
        self.io += o.io;
    }
}

/// Motion cross product `v ×ₘ w`.
#[inline(always)]
fn cross_motion(v: &Vector3<f64>, w: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(0.0, -v[0] * w[2] + w[0] * v[2], v[0] * w[1] - w[0] * v[1])
}

/// Force cross product `v ×* f`.
#[inline(always)]
fn cross_force(v: &Vector3<f64>, f: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v[1] * f[2] - v[2] * f[1], -v[0] * f[2], v[0] * f[1])
}

/// `n × r` for the plane normal n: a quarter turn counter-clockwise.
#[inline(always)]
pub(crate) fn perp(r: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-r[1], r[0])
}

/// Scratch space for the algorithms on one [`Model`]: reuse it across steps.
#[derive(Debug, Clone)]
pub struct Data<const N: usize> {
    /// World angle of each body frame.
    pub angle: [f64; N],
    /// `(cos, sin)` of each body angle.
    pub cs: [Vector2<f64>; N],
    /// World position of each joint (= body frame origin).
    pub origin: [Vector2<f64>; N],
    /// World position of each body's centre of mass.
    pub com: [Vector2<f64>; N],
    /// Joint motion subspaces in the world frame.
    pub s: [Vector3<f64>; N],
    pub body_inertia: [Inertia2; N],
    pub composite: [Inertia2; N],
    pub twist: [Vector3<f64>; N],
    pub acc: [Vector3<f64>; N],
    pub force: [Vector3<f64>; N],
    /// Mass matrix `M(q)` (after [`crba`]).
    pub m: MatN<N>,
    /// `h = C q̇ + G` (after [`nonlinear_effects`]).
    pub h: VecN<N>,
    /// `G(q)` (after [`gravity`]).
    pub g: VecN<N>,
    /// Joint torques (after [`rnea`]).
    pub tau: VecN<N>,
    /// Accelerations (after [`forward_dynamics`]).
    pub qdd: VecN<N>,
    /// Spatial force the ground applies through the pivot (after an RNEA pass).
    pub root_force: Vector3<f64>,
    /// Cholesky factor of M (after [`forward_dynamics`]).
    pub chol: MatN<N>,
}

impl<const N: usize> Data<N> {
    /// Allocate the workspace for `model` (once; every algorithm then reuses it).
    pub fn new(_model: &Model<N>) -> Self {
        let z2 = Vector2::zeros();
        let z3 = Vector3::zeros();
        Data {
            angle: [0.0; N],
            cs: [z2; N],
            origin: [z2; N],
            com: [z2; N],
            s: [z3; N],
            body_inertia: [Inertia2::default(); N],
            composite: [Inertia2::default(); N],
            twist: [z3; N],
            acc: [z3; N],
            force: [z3; N],
            m: MatN::<N>::zeros(),
            h: VecN::<N>::zeros(),
            g: VecN::<N>::zeros(),
            tau: VecN::<N>::zeros(),
            qdd: VecN::<N>::zeros(),
            root_force: z3,
            chol: MatN::<N>::zeros(),
        }
    }
}

#[inline(always)]
fn rotate(cs: &Vector2<f64>, v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(cs[0] * v[0] - cs[1] * v[1], cs[1] * v[0] + cs[0] * v[1])
}

/// Forward kinematics: body poses, centres of mass, joint axes and world inertias.
#[inline(always)]
pub fn forward_kinematics<const N: usize>(model: &Model<N>, data: &mut Data<N>, q: &VecN<N>) {
    for i in 0..N {
        let (cs, o) = place_body(model, data, q, i);
        let com = o + rotate(&cs, &model.com[i]);
        data.com[i] = com;
        data.s[i] = model.sign[i] * Vector3::new(1.0, o[1], -o[0]);
        let m = model.mass[i];
        data.body_inertia[i] = Inertia2 {
            m,
            hx: m * com[0],
            hz: m * com[1],
            io: model.inertia[i] + m * com.norm_squared(),
        };
    }
}

/// The positions part of [`forward_kinematics`] only (`angle`, `cs`, `origin`): enough for
/// [`frame_position`] and [`frame_angle`], not for dynamics.
pub fn forward_positions<const N: usize>(model: &Model<N>, data: &mut Data<N>, q: &VecN<N>) {
    for i in 0..N {
        place_body(model, data, q, i);
    }
}

/// Body i's world angle, `(cos, sin)` and joint origin from its parent's (into `data`, and
/// returned): one step of the kinematics passes.
#[inline(always)]
fn place_body<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    i: usize,
) -> (Vector2<f64>, Vector2<f64>) {
    let p = model.parent[i];
    let (pa, po, pcs) = if p == ROOT {
        (0.0, Vector2::zeros(), Vector2::new(1.0, 0.0))
    } else {
        (data.angle[p], data.origin[p], data.cs[p])
    };
    let a = pa + model.angle0[i] + model.sign[i] * q[i];
    let (s, c) = super::trig::sin_cos(a);
    let cs = Vector2::new(c, s);
    let o = po + rotate(&pcs, &model.offset[i]);
    data.angle[i] = a;
    data.cs[i] = cs;
    data.origin[i] = o;
    (cs, o)
}

#[inline(always)]
fn composite_inertias<const N: usize>(model: &Model<N>, data: &mut Data<N>) {
    data.composite = data.body_inertia;
    for i in (0..N).rev() {
        let p = model.parent[i];
        if p != ROOT {
            let c = data.composite[i];
            data.composite[p].add(&c);
        }
    }
}

#[inline(always)]
pub(crate) fn crba_after_kinematics<const N: usize>(model: &Model<N>, data: &mut Data<N>) {
    composite_inertias(model, data);
    let mut m = MatN::<N>::zeros();
    for i in 0..N {
        let f = data.composite[i].apply(&data.s[i]);
        for j in 0..i {
            if model.ancestor[i][j] {
                let v = f.dot(&data.s[j]);
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m[(i, i)] = f.dot(&data.s[i]) + if i > 0 { model.rotor_inertia } else { 0.0 };
    }
    data.m = m;
}

/// Composite rigid-body algorithm: the joint-space mass matrix `M(q)`.
pub fn crba<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
) -> &'a MatN<N> {
    forward_kinematics(model, data, q);
    crba_after_kinematics(model, data);
    &data.m
}

/// Recursive Newton–Euler after kinematics; writes `data.tau` and `data.root_force`.
#[inline(always)]
fn rnea_after_kinematics<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    qd: &VecN<N>,
    qdd: Option<&VecN<N>>,
    gravity: bool,
) {
    let a0 = if gravity {
        Vector3::new(0.0, 0.0, model.gravity)
    } else {
        Vector3::zeros()
    };
    for i in 0..N {
        let p = model.parent[i];
        let (vp, ap) = if p == ROOT {
            (Vector3::zeros(), a0)
        } else {
            (data.twist[p], data.acc[p])
        };
        let s = data.s[i];
        let v = vp + s * qd[i];
        let mut a = ap + cross_motion(&vp, &s) * qd[i];
        if let Some(qdd) = qdd {
            a += s * qdd[i];
        }
        let inertia = &data.body_inertia[i];
        data.force[i] = inertia.apply(&a) + cross_force(&v, &inertia.apply(&v));
        data.twist[i] = v;
        data.acc[i] = a;
    }
    data.root_force = Vector3::zeros();
    for i in (0..N).rev() {
        let f = data.force[i];
        data.tau[i] = data.s[i].dot(&f);
        if i > 0 {
            if let Some(qdd) = qdd {
                data.tau[i] += model.rotor_inertia * qdd[i];
            }
        }
        let p = model.parent[i];
        if p == ROOT {
            data.root_force += f;
        } else {
            data.force[p] += f;
        }
    }
}

/// Inverse dynamics (RNEA): `τ = M(q) q̈ + C(q, q̇) q̇ + G(q)`.
pub fn rnea<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    qdd: &VecN<N>,
) -> &'a VecN<N> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, qd, Some(qdd), true);
    &data.tau
}

/// `h(q, q̇) = C(q, q̇) q̇ + G(q)`: RNEA with `q̈ = 0`.
pub fn nonlinear_effects<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> &'a VecN<N> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
    &data.h
}

/// Generalised gravity `G(q) = ∂V/∂q`.
pub fn gravity<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
) -> &'a VecN<N> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, &VecN::<N>::zeros(), None, true);
    data.g = data.tau;
    &data.g
}

/// Cholesky factorisation `A = L Lᵀ` of a symmetric positive definite `A` into `l` (lower
/// triangle); false if `A` is not positive definite.
#[inline(always)]
pub fn cholesky_in_place<const N: usize>(a: &MatN<N>, l: &mut MatN<N>) -> bool {
    for j in 0..N {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        // Also rejects NaN.
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        let inv = 1.0 / d;
        for i in j + 1..N {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s * inv;
        }
    }
    true
}

/// Solve `L Lᵀ x = b` in place with the factor of [`cholesky_in_place`].
#[inline(always)]
pub fn cholesky_solve<const N: usize>(l: &MatN<N>, b: &mut VecN<N>) {
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..N).rev() {
        let mut s = b[i];
        for k in i + 1..N {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// `M(q)` and `h(q, q̇)` together, sharing one kinematics pass (into `data.m`, `data.h`).
pub fn mass_and_nonlinear_effects<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) {
    forward_kinematics(model, data, q);
    crba_after_kinematics(model, data);
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
}

/// `h(q, q̇)` into `data.h` when `data` already holds the kinematics of q (e.g. after
/// [`crba`]): [`mass_and_nonlinear_effects`] without its first two passes.
pub fn nonlinear_effects_after_kinematics<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    qd: &VecN<N>,
) {
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
}

/// Inverse of a symmetric positive definite matrix (Cholesky), allocation-free.
pub fn spd_inverse<const N: usize>(a: &MatN<N>) -> Result<MatN<N>, DynamicsError> {
    let mut l = MatN::<N>::zeros();
    if !cholesky_in_place(a, &mut l) {
        return Err(DynamicsError::NotPositiveDefinite);
    }
    // W = L⁻¹ (lower triangular) by forward substitution, then A⁻¹ = Wᵀ W (symmetric).
    let mut w = [[0.0; N]; N];
    for j in 0..N {
        w[j][j] = 1.0 / l[(j, j)];
        for i in j + 1..N {
            let mut s = 0.0;
            for k in j..i {
                s -= l[(i, k)] * w[k][j];
            }
            w[i][j] = s / l[(i, i)];
        }
    }
    let mut inv = MatN::<N>::zeros();
    for i in 0..N {
        for j in 0..=i {
            let mut s = 0.0;
            for row in w.iter().skip(i) {
                s += row[i] * row[j];
            }
            inv[(i, j)] = s;
            inv[(j, i)] = s;
        }
    }
    Ok(inv)
}

/// Solve `A x = b` for symmetric positive definite `A` (Cholesky), allocation-free.
pub fn spd_solve<const N: usize>(a: &MatN<N>, b: &VecN<N>) -> Result<VecN<N>, DynamicsError> {
    let mut l = MatN::<N>::zeros();
    if !cholesky_in_place(a, &mut l) {
        return Err(DynamicsError::NotPositiveDefinite);
    }
    let mut x = *b;
    cholesky_solve(&l, &mut x);
    Ok(x)
}

/// Forward dynamics `q̈ = M⁻¹(τ − h)` for a generalised force `τ` (= `B u + d`):
/// CRBA + RNEA + Cholesky, sharing one kinematics pass.
pub fn forward_dynamics<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    tau: &VecN<N>,
) -> Result<&'a VecN<N>, DynamicsError> {
    forward_kinematics(model, data, q);
    crba_after_kinematics(model, data);
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
    let m = data.m;
    if !cholesky_in_place(&m, &mut data.chol) {
        return Err(DynamicsError::NotPositiveDefinite);
    }
    data.qdd = tau - data.h;
    let l = data.chol;
    cholesky_solve(&l, &mut data.qdd);
    Ok(&data.qdd)
}

/// World position of a frame (after [`forward_kinematics`]).
pub fn frame_position<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
) -> Vector2<f64> {
    let f = &model.frames[frame];
    data.origin[f.body] + rotate(&data.cs[f.body], &f.offset)
}

/// World angle of a frame (after [`forward_kinematics`]).
pub fn frame_angle<const N: usize>(model: &Model<N>, data: &Data<N>, frame: usize) -> f64 {
    let f = &model.frames[frame];
    data.angle[f.body] + f.angle
}

/// Jacobian `∂p/∂q` (2×N) of a world point `p` fixed on `body` (after kinematics).
pub fn point_jacobian<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    body: usize,
    p: &Vector2<f64>,
) -> SMatrix<f64, 2, N> {
    let mut j = SMatrix::<f64, 2, N>::zeros();
    for k in 0..N {
        if model.ancestor[body][k] {
            let c = model.sign[k] * perp(p - data.origin[k]);
            j[(0, k)] = c[0];
            j[(1, k)] = c[1];
        }
    }
    j
}

/// Jacobian (2×N) of a frame's position (after kinematics).
pub fn frame_jacobian<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
) -> SMatrix<f64, 2, N> {
    let p = frame_position(model, data, frame);
    point_jacobian(model, data, model.frames[frame].body, &p)
}

/// Velocity of the body point at world position `p` from the body twists (after [`forward_velocity`]).
#[inline]
fn point_velocity_from_twist(v: &Vector3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(v[1] - v[0] * p[1], v[2] + v[0] * p[0])
}

/// Body twists for velocities `qd` (after kinematics).
pub fn forward_velocity<const N: usize>(model: &Model<N>, data: &mut Data<N>, qd: &VecN<N>) {
    for i in 0..N {
        let p = model.parent[i];
        let vp = if p == ROOT {
            Vector3::zeros()
        } else {
            data.twist[p]
        };
        data.twist[i] = vp + data.s[i] * qd[i];
    }
}

/// `J̇ q̇` of a world point fixed on `body` (after kinematics and [`forward_velocity`]).
pub fn point_jdot_qd<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    body: usize,
    p: &Vector2<f64>,
    qd: &VecN<N>,
) -> Vector2<f64> {
    let vp = point_velocity_from_twist(&data.twist[body], p);
    let mut a = Vector2::zeros();
    for k in 0..N {
        if model.ancestor[body][k] {
            let vo = point_velocity_from_twist(&data.twist[k], &data.origin[k]);
            a += model.sign[k] * qd[k] * perp(vp - vo);
        }
    }
    a
}

/// `J̇ q̇` of a frame (after kinematics and [`forward_velocity`]).
pub fn frame_jdot_qd<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
    qd: &VecN<N>,
) -> Vector2<f64> {
    let p = frame_position(model, data, frame);
    point_jdot_qd(model, data, model.frames[frame].body, &p, qd)
}

/// Velocity of a frame (after kinematics and [`forward_velocity`]).
pub fn frame_velocity<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
) -> Vector2<f64> {
    let p = frame_position(model, data, frame);
    point_velocity_from_twist(&data.twist[model.frames[frame].body], &p)
}

/// Centre of mass of the whole robot (after kinematics).
pub fn center_of_mass<const N: usize>(model: &Model<N>, data: &Data<N>) -> Vector2<f64> {
    let mut c = Vector2::zeros();
    for i in 0..N {
        c += model.mass[i] * data.com[i];
    }
    c / model.total_mass
}

/// Jacobian (2×N) of the centre of mass (after kinematics).
pub fn com_jacobian<const N: usize>(model: &Model<N>, data: &Data<N>) -> SMatrix<f64, 2, N> {
    let mut j = SMatrix::<f64, 2, N>::zeros();
    for i in 0..N {
        if model.mass[i] > 0.0 {
            j += model.mass[i] * point_jacobian(model, data, i, &data.com[i]);
        }
    }
    j / model.total_mass
}

/// Velocity of the centre of mass (after kinematics and [`forward_velocity`]).
pub fn com_velocity<const N: usize>(model: &Model<N>, data: &Data<N>) -> Vector2<f64> {
    let mut v = Vector2::zeros();
    for i in 0..N {
        v += model.mass[i] * point_velocity_from_twist(&data.twist[i], &data.com[i]);
    }
    v / model.total_mass
}

/// `J̇_com q̇` (after kinematics and [`forward_velocity`]).
pub fn com_jdot_qd<const N: usize>(model: &Model<N>, data: &Data<N>, qd: &VecN<N>) -> Vector2<f64> {
    let mut a = Vector2::zeros();
    for i in 0..N {
        if model.mass[i] > 0.0 {
            a += model.mass[i] * point_jdot_qd(model, data, i, &data.com[i], qd);
        }
    }
    a / model.total_mass
}

/// Kinetic energy `½ q̇ᵀ M q̇`, computed from the body twists (independently of CRBA).
pub fn kinetic_energy<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> f64 {
    forward_kinematics(model, data, q);
    forward_velocity(model, data, qd);
    let mut t = 0.0;
    for i in 0..N {
        let v = data.twist[i];
        t += 0.5 * v.dot(&data.body_inertia[i].apply(&v));
        if i > 0 {
            t += 0.5 * model.rotor_inertia * qd[i] * qd[i];
        }
    }
    t
}

/// Potential energy `Σ m g z_com`, zero at the stance-foot height.
pub fn potential_energy<const N: usize>(model: &Model<N>, data: &mut Data<N>, q: &VecN<N>) -> f64 {
    forward_kinematics(model, data, q);
    (0..N)
        .map(|i| model.mass[i] * model.gravity * data.com[i][1])
        .sum()
}

/// Ground reaction force `[F_x, F_z]` on the stance foot during single support for the
/// motion `(q, q̇, q̈)`, with no external force (`m (a_com + g e_z)`); subtract any external
/// force acting on the robot. Leaves the kinematics of `q` in `data`.
pub fn stance_force<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    qdd: &VecN<N>,
) -> Vector2<f64> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, qd, Some(qdd), true);
    Vector2::new(data.root_force[1], data.root_force[2])
}

/// Swing-foot position `[p_h, p_v]` (horizontal position and height above the stance foot;
/// the switching surface is `p_v = 0, p_h > 0`, eq. 5). Leaves only positions in `data`
/// ([`forward_positions`]).
pub fn swing_foot<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
) -> Vector2<f64> {
    forward_positions(model, data, q);
    frame_position(model, data, model.swing_foot)
}

/// The first frame other than the feet (the swing foot and the stance-foot contact) lying more
/// than `tol` below the ground, with its depth (after kinematics).
pub fn frame_below_ground<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    tol: f64,
) -> Option<(usize, f64)> {
    model.frames.iter().enumerate().find_map(|(i, f)| {
        if i == model.swing_foot || (f.body == 0 && f.offset.norm() == 0.0) {
            return None;
        }
        let z = frame_position(model, data, i)[1];
        (z < -tol).then_some((i, -z))
    })
}
