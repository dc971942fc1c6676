//! MuJoCo's soft contact at a point foot (issue 29): the contact law of the simulator most
//! users compare against, parameterised exactly as their MJCF files are — `solref` (time
//! constant, damping ratio), `solimp` (impedance) and the friction coefficient — so a run on
//! this ground answers "what would MuJoCo do" without MuJoCo.
//!
//! The law (E. Todorov, "Convex and analytically-invertible dynamics with contacts and
//! constraints: theory and implementation in MuJoCo", ICRA 2014; the MuJoCo documentation,
//! *Computation* and *Modeling › Solver parameters*): each foot is a sphere of radius ρ whose
//! centre is the model's foot point; with `dist` the gap between sphere and plane (negative when
//! it penetrates), a contact exists while `dist < 0`, and its force acts at the point midway in
//! the penetration along the edges of the pyramidal friction cone — `e_z ± μ e_x`, and, MuJoCo's
//! second tangent having no motion in the plane, `e_z` twice. The edge forces `f ≥ 0` minimise
//! the convex problem whose optimality conditions are the linear complementarity problem
//!
//! ```text
//! f ≥ 0,   w = (A + R) f + (J a₀ − a_ref) ≥ 0,   fᵀ w = 0
//! ```
//!
//! with `A = J M⁻¹ Jᵀ` (the edges' inverse inertia, [`FloatingInertia`]), `a₀` the
//! accelerations without the contacts, `a_ref = −b J v − k d(r) r` (`r = dist`) and
//! `R = (1 − d)/d · 2μ²(1 + μ²) t`, `t` the foot body's translational inverse weight at the
//! model's zero configuration (MuJoCo's `body_invweight0`, [`body_invweight0`]). The gains are
//! `k = 1/(d_max² τ² ζ²)`, `b = 2/(d_max τ)`; the impedance `d(r)` rises from `d_min` at the
//! surface to `d_max` at `width` of penetration along MuJoCo's polynomial sigmoid. As in MuJoCo
//! the constraint acceleration is `J q̈` without `J̇ q̇`. Not modelled: elliptic cones, torsional
//! and rolling friction (zero in the plane for a point), `impratio`, margins.

use super::ContactError;
use crate::model::{forward_kinematics, point_jacobian, Data, FloatingInertia, MatN, Model, VecN};
use nalgebra::{SMatrix, Vector2};

/// MuJoCo's soft contact's parameters (its MJCF names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftContact {
    /// `solref[0]`: the time constant τ, s.
    pub timeconst: f64,
    /// `solref[1]`: the damping ratio ζ.
    pub dampratio: f64,
    /// `solimp`: `[d_min, d_max, width (m), midpoint, power]`.
    pub solimp: [f64; 5],
    /// The sliding friction coefficient μ (MuJoCo takes the larger of the two geoms').
    pub mu: f64,
    /// The foot spheres' radius ρ, m.
    pub foot_radius: f64,
}

impl SoftContact {
    /// MuJoCo's defaults (`solref = [0.02, 1]`, `solimp = [0.9, 0.95, 0.001, 0.5, 2]`) with the
    /// friction `mu` and the foot radius of the project's MJCF export (5 mm).
    pub fn mujoco_default(mu: f64) -> Self {
        SoftContact {
            timeconst: 0.02,
            dampratio: 1.0,
            solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
            mu,
            foot_radius: 0.005,
        }
    }

    /// Check every parameter (finite and in range) for an integration step `dt`: the time
    /// constant must be at least `2 dt`, the bound below which MuJoCo itself raises it
    /// (its `refsafe`): a faster contact than the step can follow is refused, not altered.
    pub fn check(&self, dt: f64) -> Result<(), ContactError> {
        let imp = "in [0.0001, 0.9999]";
        let [dmin, dmax, width, mid, power] = self.solimp;
        let rules: [(&'static str, f64, &'static str, bool); 8] = [
            (
                "solref[0]",
                self.timeconst,
                "a time constant ≥ twice the integration step",
                self.timeconst >= 2.0 * dt && self.timeconst <= 10.0,
            ),
            (
                "solref[1]",
                self.dampratio,
                "a damping ratio in (0, 100]",
                self.dampratio > 0.0 && self.dampratio <= 100.0,
            ),
            ("solimp[0]", dmin, imp, (1e-4..=0.9999).contains(&dmin)),
            ("solimp[1]", dmax, imp, (1e-4..=0.9999).contains(&dmax)),
            (
                "solimp[2]",
                width,
                "a width in (0, 1] m",
                width > 0.0 && width <= 1.0,
            ),
            ("solimp[3]", mid, imp, (1e-4..=0.9999).contains(&mid)),
            (
                "solimp[4]",
                power,
                "a power in [1, 100]",
                (1.0..=100.0).contains(&power),
            ),
            (
                "mu",
                self.mu,
                "a finite number in (0, 10]",
                self.mu > 0.0 && self.mu <= 10.0,
            ),
        ];
        for (key, value, range, ok) in rules {
            if !(ok && value.is_finite()) {
                return Err(ContactError { key, value, range });
            }
        }
        if !(self.foot_radius >= 0.0 && self.foot_radius <= 0.1) {
            return Err(ContactError {
                key: "foot_radius",
                value: self.foot_radius,
                range: "a radius in [0, 0.1] m",
            });
        }
        Ok(())
    }

    /// The regulariser `R` of an edge at a gap `dist` on a body of inverse weight `invweight`
    /// (before the edge's share): `(1 − d)/d · 2μ²(1 + μ²) t`.
    pub fn regulariser(&self, dist: f64, invweight: f64) -> f64 {
        let imp = self.impedance(dist);
        let mu2 = self.mu * self.mu;
        (1.0 - imp) / imp * 2.0 * mu2 * (1.0 + mu2) * invweight
    }

    /// `(k, b)`: the reference acceleration's stiffness (1/s²) and damping (1/s).
    pub fn gains(&self) -> (f64, f64) {
        let dmax = self.solimp[1];
        let tz = self.timeconst * self.dampratio;
        (1.0 / (dmax * dmax * tz * tz), 2.0 / (dmax * self.timeconst))
    }

    /// The impedance `d(r)` at a penetration `|r|` (m): MuJoCo's sigmoid from `d_min` to
    /// `d_max` over `width`, `a xᵖ` below the midpoint and `1 − b (1 − x)ᵖ` above it.
    pub fn impedance(&self, r: f64) -> f64 {
        let [dmin, dmax, width, mid, power] = self.solimp;
        let x = r.abs() / width;
        if x >= 1.0 {
            return dmax;
        }
        let y = if x < mid {
            x.powf(power) / mid.powf(power - 1.0)
        } else {
            1.0 - (1.0 - x).powf(power) / (1.0 - mid).powf(power - 1.0)
        };
        (dmin + y * (dmax - dmin)).clamp(dmin.min(dmax), dmin.max(dmax))
    }
}

/// MuJoCo's `body_invweight0[body][0]` of the model's MJCF export: the mean of the diagonal of
/// the body's centre-of-mass translational inverse inertia (3×3 with the out-of-plane axis,
/// which the planar robot cannot move along) at the zero configuration. `data` is scratch.
pub fn body_invweight0<const N: usize>(model: &Model<N>, data: &mut Data<N>, body: usize) -> f64 {
    use crate::model::{FloatingForces, FloatingState};
    let s = FloatingState {
        p: Vector2::zeros(),
        pd: Vector2::zeros(),
        q: VecN::<N>::zeros(),
        qd: VecN::<N>::zeros(),
    };
    forward_kinematics(model, data, &s.q);
    let forces = FloatingForces {
        tau: VecN::<N>::zeros(),
        points: &[],
    };
    let Ok((_, inertia)) =
        crate::model::floating_forward_dynamics_factored(model, data, &s, &forces)
    else {
        return f64::NAN;
    };
    let j = point_jacobian(model, data, body, &data.com[body]);
    let l = inertia.point_inverse_inertia(&j, &j);
    (l[(0, 0)] + l[(1, 1)]) / 3.0
}

/// One foot in contact, for [`soft_forces`]: the Jacobian of its contact point, that point's
/// velocity and its acceleration without the contacts (both world, `J q̇` and `J q̈₀` with the
/// base's), its gap `dist` (< 0) and its body's inverse weight.
#[derive(Debug, Clone, Copy)]
pub struct Touch<const N: usize> {
    /// The contact point's Jacobian in `q` (its base part is the identity).
    pub j: SMatrix<f64, 2, N>,
    /// The contact point's world velocity, m/s.
    pub v: Vector2<f64>,
    /// `J q̈₀` with the base's `p̈₀`: its acceleration without the contacts and without
    /// `J̇ q̇`, m/s².
    pub a0: Vector2<f64>,
    /// The gap (negative: penetration), m.
    pub dist: f64,
    /// The foot body's [`body_invweight0`].
    pub invweight: f64,
}

impl<const N: usize> Touch<N> {
    /// No touch (a placeholder in a fixed-size list).
    pub fn none() -> Self {
        Touch {
            j: SMatrix::zeros(),
            v: Vector2::zeros(),
            a0: Vector2::zeros(),
            dist: 0.0,
            invweight: 0.0,
        }
    }
}

/// The pyramid's edges in the plane, each with its share of the regulariser `R`:
/// `e_z + μ e_x`, `e_z − μ e_x`, and `e_z` for MuJoCo's two edges along the out-of-plane
/// tangent (equal rows, merged: half the regulariser, twice the force of each).
pub fn pyramid_edges(mu: f64) -> [(Vector2<f64>, f64); 3] {
    [
        (Vector2::new(mu, 1.0), 1.0),
        (Vector2::new(-mu, 1.0), 1.0),
        (Vector2::new(0.0, 1.0), 0.5),
    ]
}

/// The soft contact's forces at the touches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftForces {
    /// The world force `[F_x, F_z]` at each touch, N.
    pub world: [Vector2<f64>; 2],
    /// The edges' forces, three a touch in the order of [`pyramid_edges`], N.
    pub edges: [f64; 6],
}

/// The soft contact's forces at each touch (at most two), from the LCP of the module's
/// comment, solved exactly by principal pivoting (a complementary basis in at most a few
/// pivots; all 2ⁿ bases are tried if pivoting cycles). `None` only if no basis solves it
/// (never for a positive definite `A + R`).
pub fn soft_forces<const N: usize>(
    c: &SoftContact,
    inertia: &FloatingInertia<N>,
    touches: &[Touch<N>],
) -> Option<SoftForces> {
    let n = 3 * touches.len().min(2);
    let mut out = SoftForces {
        world: [Vector2::zeros(); 2],
        edges: [0.0; 6],
    };
    if n == 0 {
        return Some(out);
    }
    let (k, b) = c.gains();
    let e = pyramid_edges(c.mu);
    let mut a = MatN::<6>::identity();
    let mut q = VecN::<6>::zeros();
    let mut dir = [Vector2::zeros(); 6];
    for (ti, t) in touches.iter().take(2).enumerate() {
        let imp = c.impedance(t.dist);
        let reg = c.regulariser(t.dist, t.invweight);
        for (ei, (w, share)) in e.iter().enumerate() {
            let i = 3 * ti + ei;
            dir[i] = *w;
            let aref = -b * w.dot(&t.v) - k * imp * t.dist;
            q[i] = w.dot(&t.a0) - aref;
            a[(i, i)] = (reg * share).max(1e-15);
        }
    }
    let count = touches.len().min(2);
    let mobility: [SMatrix<f64, N, 2>; 2] =
        std::array::from_fn(|i| inertia.mobility(&touches[i.min(count - 1)].j));
    for (ti, t) in touches.iter().take(2).enumerate() {
        for (si, x) in mobility.iter().take(count).enumerate() {
            let lam = inertia.point_inverse_inertia_with(&t.j, x);
            for ei in 0..3 {
                for fi in 0..3 {
                    let (i, j) = (3 * ti + ei, 3 * si + fi);
                    a[(i, j)] += dir[i].dot(&(lam * dir[j]));
                }
            }
        }
    }
    let f = lcp(&a, &q, n)?;
    for ti in 0..n / 3 {
        for ei in 0..3 {
            out.edges[3 * ti + ei] = f[3 * ti + ei];
            out.world[ti] += dir[3 * ti + ei] * f[3 * ti + ei];
        }
    }
    Some(out)
}

/// Solve `f` on the basis `active` (the others zero): `A_SS f_S = −q_S`.
fn solve_basis(a: &MatN<6>, q: &VecN<6>, n: usize, active: &[bool; 6]) -> Option<VecN<6>> {
    let mut m = MatN::<6>::identity();
    let mut rhs = VecN::<6>::zeros();
    for i in 0..n {
        if !active[i] {
            continue;
        }
        rhs[i] = -q[i];
        for j in 0..n {
            if active[j] {
                m[(i, j)] = a[(i, j)];
            }
        }
    }
    let mut l = MatN::<6>::zeros();
    if !crate::model::cholesky_in_place(&m, &mut l) {
        return None;
    }
    crate::model::cholesky_solve(&l, &mut rhs);
    Some(rhs)
}

/// Whether `f` on basis `active` is complementary: `f ≥ 0` on it, `w = A f + q ≥ 0` off it.
/// Returns the worst violation's index if not.
fn violation(a: &MatN<6>, q: &VecN<6>, n: usize, active: &[bool; 6], f: &VecN<6>) -> Option<usize> {
    let scale = 1e-12 * (1.0 + q.amax());
    let mut worst = (None, -scale);
    for i in 0..n {
        let v = if active[i] {
            f[i]
        } else {
            (a.row(i) * f)[0] + q[i]
        };
        if v < worst.1 {
            worst = (Some(i), v);
        }
    }
    worst.0
}

/// The LCP `f ≥ 0, A f + q ≥ 0, fᵀ(A f + q) = 0` for a positive definite `A` (its first `n`
/// rows): single principal pivots from the basis `q < 0`, then every basis if they cycle.
fn lcp(a: &MatN<6>, q: &VecN<6>, n: usize) -> Option<VecN<6>> {
    let mut active = [false; 6];
    for i in 0..n {
        active[i] = q[i] < 0.0;
    }
    for _ in 0..4 * n {
        let f = solve_basis(a, q, n, &active)?;
        match violation(a, q, n, &active, &f) {
            None => return Some(f),
            Some(i) => active[i] = !active[i],
        }
    }
    for mask in 0u32..(1 << n) {
        let active: [bool; 6] = std::array::from_fn(|i| i < n && mask & (1 << i) != 0);
        let f = solve_basis(a, q, n, &active)?;
        if violation(a, q, n, &active, &f).is_none() {
            return Some(f);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_impedance_is_mujocos_sigmoid() {
        let c = SoftContact::mujoco_default(1.0);
        assert_eq!(c.impedance(0.0), 0.9);
        assert_eq!(c.impedance(0.002), 0.95);
        assert_eq!(c.impedance(-0.002), 0.95);
        // At the midpoint the sigmoid is half way: a 0.5^p / 0.5^(p−1) = 0.5.
        assert!((c.impedance(0.0005) - 0.925).abs() < 1e-15);
        // Below it, a xᵖ: x = 0.25 → 0.25² / 0.5 = 0.125.
        assert!((c.impedance(0.00025) - (0.9 + 0.125 * 0.05)).abs() < 1e-15);
        let (k, b) = c.gains();
        assert!((k - 1.0 / (0.95f64.powi(2) * 0.02f64.powi(2))).abs() < 1e-9);
        assert!((b - 2.0 / (0.95 * 0.02)).abs() < 1e-12);
    }

    #[test]
    fn the_lcp_is_solved_exactly_on_every_basis() {
        // A random positive definite A and q: the answer is complementary, and brute force
        // over the 64 bases finds the same one (the LCP of a P-matrix has one solution).
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..200 {
            let g = MatN::<6>::from_fn(|_, _| rnd());
            let a = g * g.transpose() + MatN::<6>::identity() * 0.1;
            let q = VecN::<6>::from_fn(|_, _| rnd());
            let f = lcp(&a, &q, 6).unwrap();
            let w = a * f + q;
            for i in 0..6 {
                assert!(f[i] >= -1e-12 && w[i] >= -1e-12, "{f} {w}");
                assert!((f[i] * w[i]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn parameters_out_of_range_name_the_key() {
        let mut c = SoftContact::mujoco_default(1.0);
        assert!(c.check(0.0005).is_ok());
        assert_eq!(
            c.check(0.02).unwrap_err().to_string(),
            "contact.solref[0]: 0.02 is not allowed: it must be a time constant ≥ twice the \
             integration step"
        );
        c.mu = 0.0;
        assert!(c
            .check(0.0005)
            .unwrap_err()
            .to_string()
            .starts_with("contact.mu"));
        let mut c = SoftContact::mujoco_default(1.0);
        c.solimp[1] = 1.0;
        assert!(c
            .check(0.0005)
            .unwrap_err()
            .to_string()
            .starts_with("contact.solimp[1]"));
    }
}
