//! Vector Bézier polynomials on `s ∈ [0, 1]` with exact first and second derivatives.

use crate::model::VecN;

/// Binomial coefficient as f64 (degrees here are small).
fn binom(n: usize, k: usize) -> f64 {
    let mut c = 1.0;
    for i in 0..k {
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c
}

/// `b(s) = Σ_k a_k C(M,k) s^k (1−s)^(M−k)` and its first two derivatives in s.
/// `coeffs` has M+1 entries (M ≥ 2). Allocation-free.
pub fn eval<const N: usize>(coeffs: &[VecN<N>], s: f64) -> (VecN<N>, VecN<N>, VecN<N>) {
    let m = coeffs.len() - 1;
    debug_assert!(m >= 2);
    let mut b = VecN::<N>::zeros();
    let mut d1 = VecN::<N>::zeros();
    let mut d2 = VecN::<N>::zeros();
    // Value: Bernstein basis of degree m.
    for (k, a) in coeffs.iter().enumerate() {
        b += a * bernstein(m, k, s);
    }
    // First derivative: m Σ (a_{k+1} − a_k) B_{k}^{m−1}.
    for k in 0..m {
        d1 += (coeffs[k + 1] - coeffs[k]) * (m as f64 * bernstein(m - 1, k, s));
    }
    // Second derivative: m (m−1) Σ (a_{k+2} − 2a_{k+1} + a_k) B_k^{m−2}.
    for k in 0..m - 1 {
        d2 += (coeffs[k + 2] - 2.0 * coeffs[k + 1] + coeffs[k])
            * ((m * (m - 1)) as f64 * bernstein(m - 2, k, s));
    }
    (b, d1, d2)
}

/// Bernstein basis polynomial `C(n,k) s^k (1−s)^(n−k)`.
#[inline]
pub fn bernstein(n: usize, k: usize, s: f64) -> f64 {
    binom(n, k) * s.powi(k as i32) * (1.0 - s).powi((n - k) as i32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn endpoints_and_derivatives() {
        let c: Vec<VecN<2>> = [0.3, -0.1, 0.7, 0.2, 0.5, -0.4]
            .iter()
            .map(|&x| Vector2::new(x, 2.0 * x * x))
            .collect();
        let (b0, d0, _) = eval(&c, 0.0);
        let (b1, d1, _) = eval(&c, 1.0);
        assert!((b0 - c[0]).norm() < 1e-15 && (b1 - c[5]).norm() < 1e-15);
        assert!((d0 - 5.0 * (c[1] - c[0])).norm() < 1e-14);
        assert!((d1 - 5.0 * (c[5] - c[4])).norm() < 1e-14);
        // Derivatives against central differences.
        for s in [0.1, 0.37, 0.8] {
            let e = 1e-5;
            let (_, d, dd) = eval(&c, s);
            let (bp, dp, _) = eval(&c, s + e);
            let (bm, dm, _) = eval(&c, s - e);
            assert!((d - (bp - bm) / (2.0 * e)).norm() < 1e-8);
            assert!((dd - (dp - dm) / (2.0 * e)).norm() < 1e-7);
        }
    }
}
