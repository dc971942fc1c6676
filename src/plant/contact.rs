//! A compliant point-foot contact with the ground (issue 29): a Hunt–Crossley normal force and
//! LuGre bristle friction, which sticks (the bristles deflect, the foot does not slide) below
//! the Coulomb bound and slides at it.
//!
//! - Normal (K. H. Hunt, F. R. E. Crossley, "Coefficient of restitution interpreted as damping
//!   in vibroimpact", J. Appl. Mech. 42, 1975): with penetration `δ = −z ≥ 0` and its rate
//!   `δ̇`, `F_n = max(0, k δⁿ (1 + d δ̇))`: continuous at touch-down (zero at `δ = 0`, unlike a
//!   linear spring–damper), never pulling, and dissipating in proportion to the impact speed —
//!   the coefficient of restitution is `e ≈ 1 − (2/3) d v` for small `d v` (`d = (3/2) α` in
//!   their notation, `e = 1 − α v`).
//! - Friction (C. Canudas de Wit, H. Olsson, K. J. Åström, P. Lischinsky, "A new model for
//!   control of systems with friction", IEEE Trans. Autom. Control 40(3), 1995), without the
//!   Stribeck effect: the bristle deflection `z` obeys `ż = v − σ₀ |v| z / (μ F_n)`, and the
//!   force on the foot is `F_t = −(σ₀ z + σ₁ ż) − σ₂ v` with `v` the foot's tangential speed. A
//!   foot pushed with less than `μ F_n` creeps to a standstill on the bristles' stiffness σ₀
//!   (stick); at `μ F_n` it slides. Out of contact (`F_n = 0`) the bristles relax (`z = 0`).

/// A compliant contact's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompliantContact {
    /// `k`, N/mⁿ.
    pub stiffness: f64,
    /// `n`: 1 (a linear spring) to 2; 1.5 is Hertz's sphere on a plane.
    pub exponent: f64,
    /// `d`, s/m: the Hunt–Crossley damping (the loss grows with the impact speed).
    pub damping: f64,
    /// Coulomb's μ.
    pub mu: f64,
    /// σ₀, N/m: the bristles' stiffness (how far a sticking foot creeps: `F_t/σ₀`).
    pub bristle_stiffness: f64,
    /// σ₁, N·s/m: the bristles' damping.
    pub bristle_damping: f64,
    /// σ₂, N·s/m: viscous friction.
    pub viscous: f64,
}

/// The contact force on a foot `[F_t, F_n]` (N, world x and z) and the bristles' rate `ż`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// `[F_x, F_z]` on the foot, N.
    pub force: [f64; 2],
    /// `ż`, m/s.
    pub bristle_rate: f64,
}

/// A contact parameter out of its range, in words (the key and the range).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("contact.{key}: {value} is not allowed: it must be {range}")]
pub struct ContactError {
    /// The parameter.
    pub key: &'static str,
    /// Its value.
    pub value: f64,
    /// Its range, in words.
    pub range: &'static str,
}

impl CompliantContact {
    /// A stiff ground (the tests' and the benchmark's; not fitted to any surface or to
    /// MuJoCo): a linear spring of 8 MN/m (RABBIT's weight sinks a foot by 39 µm) with
    /// Hunt–Crossley damping d = 100 s/m, μ = 0.7, LuGre bristles σ₀ = 1 MN/m without bristle
    /// damping, viscous σ₂ = 2000 N·s/m.
    pub fn stiff() -> Self {
        CompliantContact {
            stiffness: 8e6,
            exponent: 1.0,
            damping: 100.0,
            mu: 0.7,
            bristle_stiffness: 1e6,
            bristle_damping: 0.0,
            viscous: 2000.0,
        }
    }

    /// Check every parameter's range (finite; `k`, `μ`, `σ₀` > 0; `n` in [1, 2]; dampings ≥ 0).
    pub fn check(&self) -> Result<(), ContactError> {
        let positive = "a finite number > 0";
        let non_negative = "a finite number ≥ 0";
        let rules: [(&'static str, f64, &'static str, bool); 7] = [
            ("stiffness", self.stiffness, positive, self.stiffness > 0.0),
            (
                "exponent",
                self.exponent,
                "in [1, 2]",
                (1.0..=2.0).contains(&self.exponent),
            ),
            ("damping", self.damping, non_negative, self.damping >= 0.0),
            ("mu", self.mu, positive, self.mu > 0.0),
            (
                "bristle_stiffness",
                self.bristle_stiffness,
                positive,
                self.bristle_stiffness > 0.0,
            ),
            (
                "bristle_damping",
                self.bristle_damping,
                non_negative,
                self.bristle_damping >= 0.0,
            ),
            ("viscous", self.viscous, non_negative, self.viscous >= 0.0),
        ];
        for (key, value, range, ok) in rules {
            if !(ok && value.is_finite()) {
                return Err(ContactError { key, value, range });
            }
        }
        Ok(())
    }

    /// The force on a foot at height `z` (m; below 0 it penetrates) moving at `[v_x, v_z]`,
    /// with bristle deflection `bristle` (m).
    pub fn force(&self, z: f64, v: [f64; 2], bristle: f64) -> ContactForce {
        let depth = -z;
        if depth <= 0.0 {
            // Out of contact the bristles relax at the rate that empties them in one
            // time constant σ₁/σ₀ (0 without bristle damping: they are reset on lift-off).
            let relax = if self.bristle_damping > 0.0 {
                -bristle * self.bristle_stiffness / self.bristle_damping
            } else {
                0.0
            };
            return ContactForce {
                force: [0.0, 0.0],
                bristle_rate: relax,
            };
        }
        let rate = -v[1];
        let fn_ =
            (self.stiffness * depth.powf(self.exponent) * (1.0 + self.damping * rate)).max(0.0);
        if fn_ == 0.0 {
            return ContactForce {
                force: [0.0, 0.0],
                bristle_rate: 0.0,
            };
        }
        let vt = v[0];
        let bound = self.mu * fn_;
        let zdot = vt - self.bristle_stiffness * vt.abs() * bristle / bound;
        let ft =
            -(self.bristle_stiffness * bristle + self.bristle_damping * zdot) - self.viscous * vt;
        ContactForce {
            force: [ft, fn_],
            bristle_rate: zdot,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ground() -> CompliantContact {
        CompliantContact {
            stiffness: 1e5,
            exponent: 1.5,
            damping: 5.0,
            mu: 0.7,
            bristle_stiffness: 1e5,
            bristle_damping: 300.0,
            viscous: 0.0,
        }
    }

    /// A point mass `m` on the contact: `(x, z, vx, vz, bristle)` rates under gravity and a
    /// horizontal push `push`.
    fn rates(c: &CompliantContact, m: f64, push: f64, s: [f64; 5]) -> [f64; 5] {
        let f = c.force(s[1], [s[2], s[3]], s[4]);
        [
            s[2],
            s[3],
            (push + f.force[0]) / m,
            f.force[1] / m - 9.81,
            f.bristle_rate,
        ]
    }

    fn rk4(c: &CompliantContact, m: f64, push: f64, s: &mut [f64; 5], dt: f64, steps: usize) {
        let add = |s: &[f64; 5], k: &[f64; 5], h: f64| std::array::from_fn(|i| s[i] + h * k[i]);
        for _ in 0..steps {
            let k1 = rates(c, m, push, *s);
            let k2 = rates(c, m, push, add(s, &k1, dt / 2.0));
            let k3 = rates(c, m, push, add(s, &k2, dt / 2.0));
            let k4 = rates(c, m, push, add(s, &k3, dt));
            for i in 0..5 {
                s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }

    #[test]
    fn a_drop_bounces_with_hunt_and_crossleys_restitution_and_rests_at_the_static_depth() {
        let mut c = ground();
        let m = 10.0;
        for (d, v_in) in [(0.02, 0.5), (0.05, 1.0), (0.1, 0.5)] {
            c.damping = d;
            // From just above the ground, moving down at v_in, without gravity's work in the
            // contact (g off for this part: the restitution is the contact's alone).
            let mut s = [0.0, 1e-9, 0.0, -v_in, 0.0];
            let dt = 1e-6;
            let mut t = 0.0;
            while s[1] <= 1e-9 || s[3] < 0.0 {
                let f = c.force(s[1], [s[2], s[3]], s[4]);
                assert!(f.force[1] >= 0.0, "pulling: {f:?}");
                let a = f.force[1] / m;
                // Semi-implicit Euler is enough at 1 µs against the ~ms contact.
                s[3] += a * dt;
                s[1] += s[3] * dt;
                t += dt;
                assert!(t < 1.0, "never left the ground");
            }
            let e = s[3] / v_in;
            let want = 1.0 - 2.0 / 3.0 * d * v_in;
            assert!(
                (e - want).abs() < 0.15 * (1.0 - want),
                "d {d}, v {v_in}: e {e} vs {want}"
            );
        }
        // At rest the depth is (m g / k)^(1/n).
        c.damping = 5.0;
        let mut s = [0.0, 0.0, 0.0, 0.0, 0.0];
        rk4(&c, m, 0.0, &mut s, 1e-5, 200_000);
        let want = -(m * 9.81 / c.stiffness).powf(1.0 / c.exponent);
        assert!(
            (s[1] - want).abs() < 1e-6 * want.abs(),
            "{} vs {want}",
            s[1]
        );
    }

    #[test]
    fn a_push_below_the_coulomb_bound_sticks_and_above_it_slides() {
        let c = ground();
        let m = 10.0;
        let bound = c.mu * m * 9.81;
        // Settle on the ground first.
        let mut rest = [0.0; 5];
        rk4(&c, m, 0.0, &mut rest, 1e-5, 100_000);
        // 80 % of the bound: the foot creeps by the bristles' deflection (presliding, a damped
        // oscillation on them) and stops; over a further second it moves by less than a µm.
        let mut s = rest;
        rk4(&c, m, 0.8 * bound, &mut s, 1e-5, 100_000);
        let x1 = s[0];
        rk4(&c, m, 0.8 * bound, &mut s, 1e-5, 100_000);
        assert!(s[2].abs() < 1e-5, "still sliding at {} m/s", s[2]);
        let crept = s[0] - x1;
        assert!(crept.abs() < 1e-6, "crept {crept} m in the second second");
        // At rest the bristles carry the push (z = F/σ₀), and the creep is millimetres.
        let z = 0.8 * bound / c.bristle_stiffness;
        assert!((s[4] - z).abs() < 1e-3 * z, "z {} vs {z}", s[4]);
        assert!(
            s[0].abs() < 10.0 * bound / c.bristle_stiffness,
            "crept {} m",
            s[0]
        );
        // 120 %: it slides, accelerating at (F − μ m g)/m once the bristles are at the bound.
        let mut s = rest;
        rk4(&c, m, 1.2 * bound, &mut s, 1e-5, 50_000);
        let v0 = s[2];
        rk4(&c, m, 1.2 * bound, &mut s, 1e-5, 50_000);
        let a = (s[2] - v0) / 0.5;
        let want = 0.2 * bound / m;
        assert!((a - want).abs() < 0.02 * want, "a {a} vs {want}");
    }

    #[test]
    fn parameters_out_of_range_name_the_key() {
        let mut c = ground();
        c.mu = 0.0;
        assert_eq!(
            c.check().unwrap_err().to_string(),
            "contact.mu: 0 is not allowed: it must be a finite number > 0"
        );
        let mut c = ground();
        c.stiffness = -1.0;
        assert!(c
            .check()
            .unwrap_err()
            .to_string()
            .starts_with("contact.stiffness"));
        let mut c = ground();
        c.exponent = f64::NAN;
        assert!(c.check().is_err());
        assert!(ground().check().is_ok());
    }
}
