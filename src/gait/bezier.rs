//! Vector Bézier polynomials on `s ∈ [0, 1]` with exact first and second derivatives.

use crate::model::VecN;

/// Largest supported Bézier degree.
pub const MAX_DEGREE: usize = 15;

/// Binomial coefficients `C(n, k)` for `n ≤ MAX_DEGREE` (Pascal's rule, at compile time).
const BINOMIAL: [[f64; MAX_DEGREE + 1]; MAX_DEGREE + 1] = {
    let mut t = [[0.0; MAX_DEGREE + 1]; MAX_DEGREE + 1];
    let mut n = 0;
    while n <= MAX_DEGREE {
        t[n][0] = 1.0;
        let mut k = 1;
        while k <= n {
            t[n][k] = t[n - 1][k - 1] + if k < n { t[n - 1][k] } else { 0.0 };
            k += 1;
        }
        n += 1;
    }
    t
};

/// `b(s) = Σ_k a_k C(M,k) s^k (1−s)^(M−k)` and its first two derivatives in s.
/// `coeffs` has M+1 entries (2 ≤ M ≤ [`MAX_DEGREE`]). Allocation-free.
pub fn eval<const N: usize>(coeffs: &[VecN<N>], s: f64) -> (VecN<N>, VecN<N>, VecN<N>) {
    let m = coeffs.len() - 1;
    assert!(
        (2..=MAX_DEGREE).contains(&m),
        "Bézier degree {m} outside 2..={MAX_DEGREE}"
    );
    // Powers s^k and (1−s)^k, k = 0..=m.
    let mut sp = [1.0; MAX_DEGREE + 1];
    let mut tp = [1.0; MAX_DEGREE + 1];
    let t = 1.0 - s;
    for k in 1..=m {
        sp[k] = sp[k - 1] * s;
        tp[k] = tp[k - 1] * t;
    }
    let rows = [&BINOMIAL[m - 2], &BINOMIAL[m - 1], &BINOMIAL[m]];
    let bern = |row: &[f64; MAX_DEGREE + 1], n: usize, k: usize| row[k] * sp[k] * tp[n - k];
    let mut b = VecN::<N>::zeros();
    let mut d1 = VecN::<N>::zeros();
    let mut d2 = VecN::<N>::zeros();
    for (k, a) in coeffs.iter().enumerate() {
        b += a * bern(rows[2], m, k);
    }
    let mf = m as f64;
    for k in 0..m {
        d1 += (coeffs[k + 1] - coeffs[k]) * (mf * bern(rows[1], m - 1, k));
    }
    for k in 0..m - 1 {
        d2 += (coeffs[k + 2] - 2.0 * coeffs[k + 1] + coeffs[k])
            * (mf * (mf - 1.0) * bern(rows[0], m - 2, k));
    }
    (b, d1, d2)
}

/// Bernstein basis polynomial `C(n,k) s^k (1−s)^(n−k)`.
pub fn bernstein(n: usize, k: usize, s: f64) -> f64 {
    let mut c = 1.0;
    for i in 0..k {
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c * s.powi(k as i32) * (1.0 - s).powi((n - k) as i32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn matches_the_bernstein_definition() {
        for m in 2..=8 {
            let c: Vec<VecN<1>> = (0..=m)
                .map(|k| VecN::<1>::new((k as f64 * 1.3).sin()))
                .collect();
            for s in [0.0, 0.2, 0.55, 1.0] {
                let direct: f64 = (0..=m).map(|k| c[k][0] * bernstein(m, k, s)).sum();
                assert!((eval(&c, s).0[0] - direct).abs() < 1e-14, "degree {m}");
            }
        }
    }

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
