//! Vector Bézier polynomials on `s ∈ [0, 1]` with exact first and second derivatives.

use crate::model::VecN;

/// Largest supported Bézier degree.
pub const MAX_DEGREE: usize = 15;

/// `b(s) = Σ_k a_k C(M,k) s^k (1−s)^(M−k)` and its first two derivatives in s.
/// `coeffs` has M+1 entries (2 ≤ M ≤ [`MAX_DEGREE`]). Allocation-free.
///
/// The Bernstein bases of degrees M−2, M−1 and M come from one de Casteljau-style recurrence
/// `B_{n+1,k} = (1−s) B_{n,k} + s B_{n,k−1}`; the derivatives are then weighted sums of the
/// coefficients, `b' = Σ a_k M (B_{M−1,k−1} − B_{M−1,k})` and likewise for `b''`, so the
/// coefficients are read once.
pub fn eval<const N: usize>(coeffs: &[VecN<N>], s: f64) -> (VecN<N>, VecN<N>, VecN<N>) {
    let m = coeffs.len() - 1;
    assert!(
        (2..=MAX_DEGREE).contains(&m),
        "Bézier degree {m} outside 2..={MAX_DEGREE}"
    );
    // The common degrees with a constant M, so that every loop unrolls.
    match m {
        3 => eval_degree(coeffs, s, 3),
        4 => eval_degree(coeffs, s, 4),
        5 => eval_degree(coeffs, s, 5),
        6 => eval_degree(coeffs, s, 6),
        7 => eval_degree(coeffs, s, 7),
        _ => eval_degree(coeffs, s, m),
    }
}

#[inline(always)]
fn eval_degree<const N: usize>(
    coeffs: &[VecN<N>],
    s: f64,
    m: usize,
) -> (VecN<N>, VecN<N>, VecN<N>) {
    const L: usize = MAX_DEGREE + 3;
    let t = 1.0 - s;
    // b2[k + 2] = B_{m−2,k}, b1[k + 1] = B_{m−1,k}, b0[k] = B_{m,k}, zero elsewhere: the
    // shifts make the k − 1 and k − 2 neighbours of the derivative weights plain reads.
    let mut b2 = [0.0; L];
    b2[2] = 1.0;
    for n in 0..m - 2 {
        for k in (0..=n + 1).rev() {
            b2[k + 2] = t * b2[k + 2] + s * b2[k + 1];
        }
    }
    let mut b1 = [0.0; L];
    for k in 0..m {
        b1[k + 1] = t * b2[k + 2] + s * b2[k + 1];
    }
    let mut b0 = [0.0; L];
    for k in 0..=m {
        b0[k] = t * b1[k + 1] + s * b1[k];
    }
    let mf = m as f64;
    let c2 = mf * (mf - 1.0);
    let mut b = VecN::<N>::zeros();
    let mut d1 = VecN::<N>::zeros();
    let mut d2 = VecN::<N>::zeros();
    for (k, a) in coeffs.iter().enumerate().take(m + 1) {
        let w1 = mf * (b1[k] - b1[k + 1]);
        let w2 = c2 * (b2[k] - 2.0 * b2[k + 1] + b2[k + 2]);
        b += a * b0[k];
        d1 += a * w1;
        d2 += a * w2;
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
    fn derivatives_match_the_hodographs() {
        // b' is the degree M−1 Bézier of M Δa_k, b'' the degree M−2 one of M(M−1) Δ²a_k.
        for m in 2..=9 {
            let c: Vec<VecN<1>> = (0..=m)
                .map(|k| VecN::<1>::new((k as f64 * 0.7 + 0.2).cos()))
                .collect();
            let mf = m as f64;
            for s in [0.0, 0.13, 0.5, 0.91, 1.0] {
                let d1: f64 = (0..m)
                    .map(|k| mf * (c[k + 1][0] - c[k][0]) * bernstein(m - 1, k, s))
                    .sum();
                let d2: f64 = (0..m - 1)
                    .map(|k| {
                        mf * (mf - 1.0)
                            * (c[k + 2][0] - 2.0 * c[k + 1][0] + c[k][0])
                            * bernstein(m - 2, k, s)
                    })
                    .sum();
                let (_, e1, e2) = eval(&c, s);
                assert!(
                    (e1[0] - d1).abs() < 1e-12,
                    "degree {m}, s {s}: {} vs {d1}",
                    e1[0]
                );
                assert!(
                    (e2[0] - d2).abs() < 1e-11,
                    "degree {m}, s {s}: {} vs {d2}",
                    e2[0]
                );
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
