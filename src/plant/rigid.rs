//! Rigid point-foot contact with Coulomb friction (issue 29): each foot is free, sticking or
//! slipping forward or backward — simulated modes with located transitions — and touch-down is
//! an instantaneous impact whose impulse respects the friction cone.
//!
//! - **In a mode** the contact forces are what keep the constrained motions at rest: a
//!   sticking foot's acceleration is zero (two equations, force `F` free), a slipping foot's
//!   normal acceleration is zero and its force lies on the cone's edge against the motion,
//!   `F = F_n (−s μ, 1)` (one equation). With `Λ` the feet's operational-space inverse
//!   inertia ([`FloatingInertia`](crate::model::FloatingInertia)) and `b` their accelerations without the contacts (with the
//!   velocity terms `J̇ q̇`), the forces solve `b + Λ F = a*`, `a*` Baumgarte's stabilisation
//!   of the constraint's drift (`a* = −2α v − α² e`, J. Baumgarte, "Stabilization of
//!   constraints and integrals of motion in dynamical systems", Comput. Methods Appl. Mech.
//!   Eng. 1, 1972).
//! - **Transitions** are the zero crossings of guards, located by the Illinois method in the
//!   step: a free foot's height (touch-down), a sticking foot's normal force and cone margin
//!   `μ F_n − |F_t|` (lift-off, slip), a slipping foot's normal force and velocity (lift-off,
//!   stop). At each the feet's modes are chosen anew: the first consistent combination of
//!   modes — forces inside the cone, non-negative normal forces, a free foot not accelerating
//!   into the ground, a foot slipping from rest accelerating the way it slips — the contact
//!   problem with Coulomb friction of F. Pfeiffer and C. Glocker, *Multibody Dynamics with
//!   Unilateral Contacts* (Wiley, 1996), solved by enumeration (at most 4² combinations). None
//!   consistent (Painlevé's paradox) or modes that switch without end in a step is an error,
//!   never a silent choice.
//! - **The impact** (touch-down of a free foot) is plastic: the same problem on velocities and
//!   impulses — a sticking foot's velocity after it zero, a slipping foot's normal velocity zero
//!   and its impulse on the cone's edge, a separating foot's impulse zero and its normal
//!   velocity non-negative (Newton's law with restitution 0 and Coulomb's law on impulses, as in
//!   D. E. Stewart, "Rigid-body dynamics with friction and impact", SIAM Review 42(1), 2000).
//!   When the touching foot sticks and the other lifts off, it is the paper's impact map (6).

use super::ContactError;
use nalgebra::{Matrix2, SMatrix, Vector2, Vector4};

/// Rigid ground with Coulomb friction at the point feet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidContact {
    /// Coulomb's μ.
    pub mu: f64,
}

impl RigidContact {
    /// Check μ (finite, in (0, 10]).
    pub fn check(&self) -> Result<(), ContactError> {
        if !(self.mu > 0.0 && self.mu <= 10.0) {
            return Err(ContactError {
                key: "mu",
                value: self.mu,
                range: "a finite number in (0, 10]",
            });
        }
        Ok(())
    }
}

/// What a foot does on rigid ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FootMode {
    /// Off the ground (or touching it without force).
    #[default]
    Free,
    /// On the ground, not sliding.
    Stick,
    /// Sliding forward (+x), friction against it.
    SlipForward,
    /// Sliding backward (−x).
    SlipBackward,
}

impl FootMode {
    /// The slip's direction `s` (±1), if the foot slips.
    pub fn slip(self) -> Option<f64> {
        match self {
            FootMode::SlipForward => Some(1.0),
            FootMode::SlipBackward => Some(-1.0),
            _ => None,
        }
    }

    /// Whether the foot is on the ground with a force.
    pub fn in_contact(self) -> bool {
        self != FootMode::Free
    }

    /// Its name in words.
    pub fn name(self) -> &'static str {
        match self {
            FootMode::Free => "free",
            FootMode::Stick => "sticking",
            FootMode::SlipForward => "slipping forward",
            FootMode::SlipBackward => "slipping backward",
        }
    }
}

/// A foot in a contact problem: its world height, velocity, and the bias `b` the contact must
/// bring to the target `a*` (accelerations, or velocities before an impact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactFoot {
    /// World velocity, m/s.
    pub v: Vector2<f64>,
    /// The motion without the contact (acceleration with `J̇ q̇`, or the velocity before the
    /// impact).
    pub bias: Vector2<f64>,
    /// What the constrained components must equal (Baumgarte's `a*`, or 0 after an impact).
    pub target: Vector2<f64>,
}

/// The contact problem at one instant: both feet and their inverse inertia `Λ_kl`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactProblem {
    /// The feet (first leg, second leg).
    pub feet: [ContactFoot; 2],
    /// `Λ_kl`: the acceleration of foot k per unit force at foot l.
    pub lambda: [[Matrix2<f64>; 2]; 2],
}

/// Whether a contact problem is on accelerations and forces (in a mode) or on velocities and
/// impulses (at an impact).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Forces, accelerations.
    Acceleration,
    /// Impulses, velocities.
    Impulse,
}

/// Below this tangential speed (m/s) a foot is at rest: it may stick or start to slip either way.
pub const REST_SPEED: f64 = 1e-6;

impl ContactProblem {
    /// The forces (impulses) in `modes`: `b + Λ F = a*` on the constrained components, `F` on
    /// the cone's edge for a slipping foot, zero for a free one. `None` if singular.
    pub fn forces(&self, mu: f64, modes: [FootMode; 2]) -> Option<[Vector2<f64>; 2]> {
        // Unknowns: (foot, direction); equations: (foot, world axis).
        let mut unknowns = [(0usize, Vector2::zeros()); 4];
        let mut rows = [(0usize, 0usize); 4];
        let (mut nu, mut nr) = (0, 0);
        for (k, m) in modes.iter().enumerate() {
            match m {
                FootMode::Free => {}
                FootMode::Stick => {
                    unknowns[nu] = (k, Vector2::x());
                    unknowns[nu + 1] = (k, Vector2::y());
                    rows[nr] = (k, 0);
                    rows[nr + 1] = (k, 1);
                    nu += 2;
                    nr += 2;
                }
                FootMode::SlipForward | FootMode::SlipBackward => {
                    let s = m.slip().unwrap_or(0.0);
                    unknowns[nu] = (k, Vector2::new(-s * mu, 1.0));
                    rows[nr] = (k, 1);
                    nu += 1;
                    nr += 1;
                }
            }
        }
        let mut out = [Vector2::zeros(); 2];
        if nu == 0 {
            return Some(out);
        }
        let mut a = SMatrix::<f64, 4, 4>::identity();
        let mut rhs = Vector4::zeros();
        for (r, &(k, axis)) in rows[..nr].iter().enumerate() {
            let foot = &self.feet[k];
            rhs[r] = foot.target[axis] - foot.bias[axis];
            for (u, (l, w)) in unknowns[..nu].iter().enumerate() {
                a[(r, u)] = (self.lambda[k][*l] * w)[axis];
            }
        }
        let x = a.lu().solve(&rhs)?;
        for (u, (l, w)) in unknowns[..nu].iter().enumerate() {
            out[*l] += w * x[u];
        }
        out.iter()
            .all(|f| f.iter().all(|x| x.is_finite()))
            .then_some(out)
    }

    /// The feet's motion (accelerations, or velocities after the impact) under `forces`.
    pub fn motion(&self, forces: &[Vector2<f64>; 2]) -> [Vector2<f64>; 2] {
        std::array::from_fn(|k| {
            self.feet[k].bias + self.lambda[k][0] * forces[0] + self.lambda[k][1] * forces[1]
        })
    }

    /// Whether `forces` in `modes` are consistent (tolerances `tol_force` on forces and
    /// `tol_motion` on the motion): inside the cone, not pulling, a free foot on the ground
    /// (`eligible`) not moving into it, a foot slipping from rest moving the way it slips.
    fn consistent(
        &self,
        c: (f64, Level),
        modes: [FootMode; 2],
        forces: &[Vector2<f64>; 2],
        eligible: [bool; 2],
        (tol_force, tol_motion): (f64, f64),
    ) -> bool {
        let (mu, level) = c;
        let motion = self.motion(forces);
        (0..2).all(|k| {
            let (f, m) = (forces[k], motion[k]);
            match modes[k] {
                // Against Baumgarte's target: the foot leaves at least as fast as the
                // constraint would hold it (the target is 0 at an impact).
                FootMode::Free => !eligible[k] || m[1] - self.feet[k].target[1] >= -tol_motion,
                FootMode::Stick => f[1] >= -tol_force && f[0].abs() <= mu * f[1] + tol_force,
                FootMode::SlipForward | FootMode::SlipBackward => {
                    let s = modes[k].slip().unwrap_or(0.0);
                    let from_rest =
                        level == Level::Impulse || self.feet[k].v[0].abs() <= REST_SPEED;
                    f[1] >= -tol_force && (!from_rest || s * m[0] >= -tol_motion)
                }
            }
        })
    }

    /// The first consistent modes and their forces, the feet on the ground being `eligible`
    /// (the others free), `avoid` tried last for each foot (the mode that just ended). A foot
    /// sliding (acceleration level, faster than [`REST_SPEED`]) can only go on sliding or lift
    /// off. `None`: no combination is consistent (Painlevé's paradox).
    pub fn select(
        &self,
        c: (f64, Level),
        eligible: [bool; 2],
        avoid: [Option<FootMode>; 2],
        tolerances: (f64, f64),
    ) -> Option<([FootMode; 2], [Vector2<f64>; 2])> {
        let (mu, level) = c;
        let candidates = |k: usize| -> ([FootMode; 4], usize) {
            use FootMode::*;
            if !eligible[k] {
                return ([Free; 4], 1);
            }
            let v = self.feet[k].v[0];
            let mut list = if level == Level::Acceleration && v.abs() > REST_SPEED {
                let slide = if v > 0.0 { SlipForward } else { SlipBackward };
                ([slide, Free, Free, Free], 2)
            } else {
                ([Stick, SlipForward, SlipBackward, Free], 4)
            };
            if let Some(a) = avoid[k] {
                if let Some(i) = list.0[..list.1].iter().position(|m| *m == a) {
                    list.0[i..list.1].rotate_left(1);
                }
            }
            list
        };
        let (a, b) = (candidates(0), candidates(1));
        for &m0 in &a.0[..a.1] {
            for &m1 in &b.0[..b.1] {
                let modes = [m0, m1];
                let Some(f) = self.forces(mu, modes) else {
                    continue;
                };
                if self.consistent(c, modes, &f, eligible, tolerances) {
                    return Some((modes, f));
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point mass `m` on the ground (the first foot alone), pushed by `p` N along x: the
    /// block of every textbook. It sticks while `|p| ≤ μ m g` (friction `−p`), else slides the
    /// way it is pushed with `a = (p ∓ μ m g)/m`; pulled up harder than its weight it lifts off.
    fn block(m: f64, push: Vector2<f64>, v: f64) -> ContactProblem {
        let g = 9.81;
        let inv = Matrix2::identity() / m;
        let bias = push / m - Vector2::new(0.0, g);
        let foot = ContactFoot {
            v: Vector2::new(v, 0.0),
            bias,
            target: Vector2::zeros(),
        };
        ContactProblem {
            feet: [foot, foot],
            lambda: [[inv, Matrix2::zeros()], [Matrix2::zeros(), inv]],
        }
    }

    #[test]
    fn a_block_sticks_inside_the_cone_slides_outside_and_lifts_off_when_pulled_up() {
        let (m, mu, g) = (2.0, 0.5, 9.81);
        let tol = (1e-9, 1e-9);
        let eligible = [true, false];
        for p in [-12.0, -9.0, 0.0, 5.0, 9.8, 9.82, 15.0] {
            let pb = block(m, Vector2::new(p, 0.0), 0.0);
            let (modes, f) = pb
                .select((mu, Level::Acceleration), eligible, [None; 2], tol)
                .unwrap();
            let a = pb.motion(&f)[0];
            if f64::abs(p) <= mu * m * g {
                assert_eq!(modes[0], FootMode::Stick, "{p}");
                assert!((f[0][0] + p).abs() < 1e-12 && (f[0][1] - m * g).abs() < 1e-12);
                assert!(a.norm() < 1e-12);
            } else {
                let s = p.signum();
                let expect = if s > 0.0 {
                    FootMode::SlipForward
                } else {
                    FootMode::SlipBackward
                };
                assert_eq!(modes[0], expect, "{p}");
                assert!((a[0] - (p - s * mu * m * g) / m).abs() < 1e-12, "{p}: {a}");
                assert!((f[0][0] + s * mu * f[0][1]).abs() < 1e-12 && a[1].abs() < 1e-12);
            }
            assert_eq!(modes[1], FootMode::Free);
        }
        // Sliding at 1 m/s it only goes on sliding (friction against the motion), even pushed
        // back; pulled up past its weight it leaves the ground.
        let pb = block(m, Vector2::new(-3.0, 0.0), 1.0);
        let (modes, f) = pb
            .select((mu, Level::Acceleration), eligible, [None; 2], tol)
            .unwrap();
        assert_eq!(modes[0], FootMode::SlipForward);
        assert!((pb.motion(&f)[0][0] - (-3.0 - mu * m * g) / m).abs() < 1e-12);
        let pb = block(m, Vector2::new(1.0, 25.0), 0.0);
        let (modes, f) = pb
            .select((mu, Level::Acceleration), eligible, [None; 2], tol)
            .unwrap();
        assert_eq!(modes[0], FootMode::Free);
        assert_eq!(f[0], Vector2::zeros());
    }

    #[test]
    fn an_impact_stops_a_block_inside_the_cone_and_slides_it_outside() {
        // At the impulse level the bias is the velocity before: (v_x, −v_n). Plastic: the
        // normal velocity after is zero; the tangential one too if μ P_n = μ m v_n suffices.
        let (m, mu) = (2.0, 0.5);
        for (vx, vn) in [(0.3, 1.0), (-0.4, 1.0), (0.8, 1.0), (-2.0, 1.0)] {
            let mut pb = block(m, Vector2::zeros(), vx);
            pb.feet[0].bias = Vector2::new(vx, -vn);
            let (modes, p) = pb
                .select((mu, Level::Impulse), [true, false], [None; 2], (1e-9, 1e-9))
                .unwrap();
            let after = pb.motion(&p)[0];
            assert!((p[0][1] - m * vn).abs() < 1e-12 && after[1].abs() < 1e-12);
            if vx.abs() <= mu * vn {
                assert_eq!(modes[0], FootMode::Stick);
                assert!(after[0].abs() < 1e-12);
            } else {
                assert!(modes[0].slip() == Some(vx.signum()), "{vx}: {modes:?}");
                assert!((after[0] - (vx - vx.signum() * mu * vn)).abs() < 1e-12);
            }
        }
        // Moving up it does not touch: no impulse.
        let mut pb = block(m, Vector2::zeros(), 0.0);
        pb.feet[0].bias = Vector2::new(0.2, 0.5);
        let (modes, p) = pb
            .select((mu, Level::Impulse), [true, false], [None; 2], (1e-9, 1e-9))
            .unwrap();
        assert_eq!((modes[0], p[0]), (FootMode::Free, Vector2::zeros()));
        assert!(RigidContact { mu: 0.0 }.check().is_err());
        assert!(RigidContact { mu: f64::NAN }.check().is_err());
    }
}
