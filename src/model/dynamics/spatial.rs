//! Planar spatial algebra in world coordinates (Featherstone, *Rigid Body Dynamics Algorithms*,
//! 2008, ch. 2, restricted to the plane): a motion vector is `[ω, vx, vz]` (angular rate and the
//! velocity of the body point at the world origin), a force vector `[n, fx, fz]` (moment about
//! the world origin and force).

use nalgebra::{Vector2, Vector3};

/// World-frame planar spatial inertia about the world origin: mass, first moment `m c`,
/// and rotational inertia about the origin `I_c + m |c|²`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inertia2 {
    /// Mass, kg.
    pub m: f64,
    /// First moment, x, kg·m.
    pub hx: f64,
    /// First moment, z, kg·m.
    pub hz: f64,
    /// Rotational inertia about the world origin, kg·m².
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
    pub(crate) fn add(&mut self, o: &Inertia2) {
        self.m += o.m;
        self.hx += o.hx;
        self.hz += o.hz;
        self.io += o.io;
    }
}

/// Motion cross product `v ×ₘ w`.
#[inline(always)]
pub(crate) fn cross_motion(v: &Vector3<f64>, w: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(0.0, -v[0] * w[2] + w[0] * v[2], v[0] * w[1] - w[0] * v[1])
}

/// Force cross product `v ×* f`.
#[inline(always)]
pub(crate) fn cross_force(v: &Vector3<f64>, f: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v[1] * f[2] - v[2] * f[1], -v[0] * f[2], v[0] * f[1])
}

/// `n × r` for the plane normal n: a quarter turn counter-clockwise.
#[inline(always)]
pub(crate) fn perp(r: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-r[1], r[0])
}

#[inline(always)]
pub(crate) fn rotate(cs: &Vector2<f64>, v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(cs[0] * v[0] - cs[1] * v[1], cs[1] * v[0] + cs[0] * v[1])
}
