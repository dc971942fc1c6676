//! Small fixed-size dense linear algebra that nalgebra does not offer for generic `N`
//! (its LU needs type-level dimensions): LU with partial pivoting, allocation-free.

use crate::model::{MatN, VecN};

/// An LU factorisation `P A = L U` of an N×N matrix.
#[derive(Debug, Clone, Copy)]
pub struct Lu<const N: usize> {
    /// Row-major: L below the diagonal (unit diagonal implied), U on and above it.
    lu: [[f64; N]; N],
    /// `1 / U_kk`.
    inv_pivot: [f64; N],
    perm: [usize; N],
    /// Smallest |pivot| relative to the largest |entry| of A: a conditioning hint.
    pub min_pivot_ratio: f64,
}

impl<const N: usize> Lu<N> {
    /// The factorisation of the identity.
    pub fn identity() -> Self {
        Lu {
            lu: std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 })),
            inv_pivot: [1.0; N],
            perm: std::array::from_fn(|i| i),
            min_pivot_ratio: 1.0,
        }
    }

    /// Factorise; `None` if a pivot is exactly zero or not finite.
    pub fn new(a: &MatN<N>) -> Option<Self> {
        let mut lu = Lu::identity();
        lu.factor(a).then_some(lu)
    }

    /// Factorise `a` into `self` (no copies); `false` if a pivot is exactly zero or not
    /// finite (then `self` is unusable).
    pub fn factor(&mut self, a: &MatN<N>) -> bool {
        self.factor_leading(a, N)
    }

    /// [`Lu::factor`] of a matrix whose last row and column are those of the identity (a
    /// decoupling matrix padded to N×N): only the leading (N−1)×(N−1) block is eliminated, and
    /// only it is read.
    pub fn factor_padded(&mut self, a: &MatN<N>) -> bool {
        self.factor_leading(a, N - 1)
    }

    /// Factorise the leading n×n block of `a`, the rest taken as the identity. Every loop runs
    /// over the full 0..N with the triangle and the block as conditions: the bounds are then
    /// constants (n is one after inlining), the compiler unrolls the whole elimination and the
    /// conditions vanish (callgrind: half the instructions of loops over k+1..n).
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn factor_leading(&mut self, a: &MatN<N>, n: usize) -> bool {
        // Row-major working copy: the elimination runs along rows.
        let m = &mut self.lu;
        let mut scale: f64 = if n < N { 1.0 } else { 0.0 };
        for i in 0..N {
            for j in 0..N {
                let v = if i < n && j < n {
                    a[(i, j)]
                } else if i == j {
                    1.0
                } else {
                    0.0
                };
                m[i][j] = v;
                // (not `f64::max`: this compiles to one `maxsd`, NaN left out as there)
                let av = v.abs();
                if av > scale {
                    scale = av;
                }
            }
            self.perm[i] = i;
            self.inv_pivot[i] = 1.0;
        }
        let mut min_pivot = if n < N { 1.0 } else { f64::INFINITY };
        for k in 0..N {
            if k >= n {
                break;
            }
            let mut p = k;
            let mut best = m[k][k].abs();
            for i in 0..N {
                if i > k && i < n {
                    let v = m[i][k].abs();
                    if v > best {
                        best = v;
                        p = i;
                    }
                }
            }
            // `!(best > 0)` also catches NaN.
            if !(best > 0.0 && best.is_finite()) {
                return false;
            }
            if best < min_pivot {
                min_pivot = best;
            }
            if p != k {
                m.swap(k, p);
                self.perm.swap(k, p);
            }
            let r = 1.0 / m[k][k];
            self.inv_pivot[k] = r;
            for i in 0..N {
                if i > k && i < n {
                    let f = m[i][k] * r;
                    m[i][k] = f;
                    for j in 0..N {
                        if j > k && j < n {
                            m[i][j] -= f * m[k][j];
                        }
                    }
                }
            }
        }
        self.min_pivot_ratio = if scale > 0.0 { min_pivot / scale } else { 0.0 };
        true
    }

    /// Solve `A x = b`.
    #[allow(clippy::needless_range_loop)]
    pub fn solve(&self, b: &VecN<N>) -> VecN<N> {
        let mut x = [0.0; N];
        for i in 0..N {
            let mut s = b[self.perm[i]];
            for k in 0..N {
                if k < i {
                    s -= self.lu[i][k] * x[k];
                }
            }
            x[i] = s;
        }
        for ii in 0..N {
            let i = N - 1 - ii;
            let mut s = x[i];
            for k in 0..N {
                if k > i {
                    s -= self.lu[i][k] * x[k];
                }
            }
            x[i] = s * self.inv_pivot[i];
        }
        VecN::<N>::from_column_slice(&x)
    }

    /// Solve `A X = B` column by column.
    pub fn solve_mat(&self, b: &MatN<N>) -> MatN<N> {
        let mut out = MatN::<N>::zeros();
        for j in 0..N {
            let col = self.solve(&b.column(j).into_owned());
            out.set_column(j, &col);
        }
        out
    }
}

/// `A B` with the last row of the product set to zero (`A`'s last row is not read): the
/// output maps' Jacobians carry a zero last row. Loops over constant bounds, so the compiler
/// unrolls and vectorises them (callgrind: under half of nalgebra's generic product at N = 5).
#[allow(clippy::needless_range_loop)]
#[inline(always)]
pub fn mul_leading_rows<const N: usize>(a: &MatN<N>, b: &MatN<N>) -> MatN<N> {
    let mut out = MatN::<N>::zeros();
    for j in 0..N {
        for k in 0..N {
            let bkj = b[(k, j)];
            for i in 0..N - 1 {
                out[(i, j)] += a[(i, k)] * bkj;
            }
        }
    }
    out
}

/// The eigen-decomposition `A = V diag(λ) Vᵀ` of a symmetric matrix by the cyclic Jacobi
/// method (Golub & Van Loan, *Matrix Computations*, 4th ed., §8.5.3): sweeps of plane rotations
/// until the off-diagonal part is below `1e-14 ‖A‖_F` (quadratic convergence: 5–8 sweeps for
/// 5×5). Eigenvalues unsorted, eigenvectors the columns of `V`. Allocation-free.
pub fn symmetric_eigen<const N: usize>(a: &MatN<N>) -> (VecN<N>, MatN<N>) {
    let scale = a.norm();
    let b = *a;
    // Plain arrays, row-major: the rotations touch two rows and columns each.
    let mut a = [[0.0; N]; N];
    let mut v = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            a[i][j] = 0.5 * (b[(i, j)] + b[(j, i)]);
        }
        v[i][i] = 1.0;
    }
    for _sweep in 0..50 {
        let mut off = 0.0;
        for (p, row) in a.iter().enumerate() {
            for x in &row[p + 1..] {
                off += x * x;
            }
        }
        // (The eigenvalues' errors are of order off²/gap, the vectors' off/gap.)
        if off.sqrt() <= 1e-14 * scale {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[p][q];
                if apq.abs() <= 1e-17 * scale {
                    continue;
                }
                // The rotation that zeroes a_pq (G&VL Algorithm 8.5.1, sym.schur2), applied
                // with Rutishauser's update formulas (τ = s / (1 + c)).
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (1.0 + theta * theta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                let tau = s / (1.0 + c);
                a[p][p] -= t * apq;
                a[q][q] += t * apq;
                a[p][q] = 0.0;
                a[q][p] = 0.0;
                for r in 0..N {
                    if r != p && r != q {
                        let (g, h) = (a[r][p], a[r][q]);
                        a[r][p] = g - s * (h + g * tau);
                        a[r][q] = h + s * (g - h * tau);
                        a[p][r] = a[r][p];
                        a[q][r] = a[r][q];
                    }
                    let (g, h) = (v[r][p], v[r][q]);
                    v[r][p] = g - s * (h + g * tau);
                    v[r][q] = h + s * (g - h * tau);
                }
            }
        }
    }
    (
        VecN::<N>::from_fn(|i, _| a[i][i]),
        MatN::<N>::from_fn(|i, j| v[i][j]),
    )
}

/// `exp(−c S) v` for a symmetric positive semi-definite `S` (`c ≥ 0`, finite). Where
/// `‖cS‖ ≤ 16` (the largest absolute row sum), the truncated Taylor series of the action with
/// scaling (Al-Mohy & Higham, *Computing the action of the matrix exponential*, SIAM J. Sci.
/// Comput. 33, 2011): `s ≤ 16` substeps of `cS/s`, `‖cS/s‖ ≤ 1`, each summed to degree 18
/// (truncation below `1/19! ≈ 8e-18` relative) or until the terms vanish, matrix–vector
/// products only. Beyond, scaling and squaring (Higham, *The scaling and squaring method for the
/// matrix exponential revisited*, SIAM J. Matrix Anal. Appl. 26, 2005): the exponential of
/// `cS/2^j`, `‖cS/2^j‖ ≤ 1/2`, by the same series, squared `j` times — at most 1,100 squarings
/// whatever `c`, so the cost is bounded (a few tens of µs at 7×7) where the substeps' would
/// grow with `c`. Allocation-free. A non-finite `c` gives NaN.
pub fn exp_neg_times<const N: usize>(s_mat: &MatN<N>, c: f64, v: &VecN<N>) -> VecN<N> {
    /// The largest `‖cS‖` done by substeps of the action.
    const MAX_SUBSTEPS: f64 = 16.0;
    if !c.is_finite() {
        return VecN::<N>::from_element(f64::NAN);
    }
    let row_sum = (0..N)
        .map(|i| (0..N).map(|j| s_mat[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let norm = row_sum * c;
    if norm <= MAX_SUBSTEPS {
        let steps = norm.ceil().max(1.0);
        let a = s_mat * (-c / steps);
        let mut y = *v;
        for _ in 0..steps as usize {
            let mut term = y;
            let mut sum = y;
            for k in 1..=18 {
                term = a * term / k as f64;
                sum += term;
                if term.amax() <= 1e-18 * sum.amax() {
                    break;
                }
            }
            y = sum;
        }
        return y;
    }
    // 2^j ≥ 2‖cS‖, computed without forming cS (which can overflow): j from the exponents.
    let j = ((row_sum.log2() + c.log2()).ceil() as i32 + 1).clamp(0, 1100);
    // c / 2^j in two factors, each a power of two ≥ 2^−1022 (exact), so no underflow on the way.
    let (j1, j2) = (j.min(1000), (j - 1000).max(0));
    let scale = c * 2f64.powi(-j1) * 2f64.powi(-j2);
    let a = s_mat * (-scale);
    let mut term = MatN::<N>::identity();
    let mut e = term;
    for k in 1..=18 {
        term = a * term / k as f64;
        e += term;
        if term.amax() <= 1e-18 * e.amax() {
            break;
        }
    }
    for _ in 0..j {
        e = e * e;
    }
    e * v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Past the substeps' range the scaling and squaring agrees with the eigen decomposition,
    /// and any finite `c` (up to 1e308) returns, at a bounded cost.
    #[test]
    fn exp_neg_times_scales_and_squares_for_large_arguments() {
        let b = MatN::<5>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        let s = b * b.transpose()
            + MatN::<5>::from_diagonal(&VecN::<5>::new(1e-3, 0.01, 0.05, 0.1, 0.3));
        let v = VecN::<5>::new(1.0, -2.0, 0.5, 3.0, -1.0);
        let (l, q) = symmetric_eigen(&s);
        for c in [20.0, 60.0, 500.0, 3e3, 1e4] {
            let want = q * VecN::<5>::from_fn(|i, _| (q.transpose() * v)[i] * (-c * l[i]).exp());
            let got = exp_neg_times(&s, c, &v);
            assert!(
                (got - want).amax() <= 1e-11 * v.amax(),
                "c = {c}: {got} vs {want}"
            );
        }
        for c in [1e30, 1e200, 1e308, f64::MAX] {
            let got = exp_neg_times(&s, c, &v);
            assert!(got.amax() < 1e-300, "c = {c}: {got}");
        }
        assert!(exp_neg_times(&s, f64::INFINITY, &v)[0].is_nan());
    }

    #[test]
    fn exp_neg_times_matches_the_eigen_decomposition() {
        let b = MatN::<5>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        let s =
            b * b.transpose() + MatN::<5>::from_diagonal(&VecN::<5>::new(0.1, 1.0, 3.0, 7.0, 20.0));
        let v = VecN::<5>::new(1.0, -2.0, 0.5, 3.0, -1.0);
        let (l, q) = symmetric_eigen(&s);
        for c in [0.0, 1e-3, 0.1, 1.0, 30.0] {
            let want = q * VecN::<5>::from_fn(|i, _| (q.transpose() * v)[i] * (-c * l[i]).exp());
            let got = exp_neg_times(&s, c, &v);
            assert!(
                (got - want).amax() <= 1e-13 * v.amax(),
                "c = {c}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn symmetric_eigen_reconstructs_the_matrix_with_orthonormal_vectors() {
        // A fixed, fully coupled symmetric matrix with a wide spread of eigenvalues, and one with
        // a repeated eigenvalue.
        let b = MatN::<5>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        let a = b * b.transpose()
            + MatN::<5>::from_diagonal(&VecN::<5>::new(1e-3, 0.1, 1.0, 10.0, 100.0));
        for m in [
            a,
            MatN::<5>::identity() * 2.0 + MatN::<5>::from_element(1.0),
        ] {
            let (l, v) = symmetric_eigen(&m);
            let back = v * MatN::<5>::from_diagonal(&l) * v.transpose();
            assert!(
                (back - m).amax() < 1e-12 * m.amax(),
                "{}",
                (back - m).amax()
            );
            assert!((v.transpose() * v - MatN::<5>::identity()).amax() < 1e-13);
            // The same eigenvalues as the characteristic's: trace and determinant.
            assert!((l.sum() - m.trace()).abs() < 1e-12 * m.trace());
            assert!((l.iter().product::<f64>() / m.determinant() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn leading_rows_product_is_the_product_without_its_last_row() {
        let a = MatN::<5>::from_fn(|i, j| (i * 5 + j) as f64 * 0.37 - 3.1);
        let b = MatN::<5>::from_fn(|i, j| ((i + 2 * j) % 7) as f64 - 2.5);
        let mut want = a * b;
        want.row_mut(4).fill(0.0);
        let mut a_garbage = a;
        a_garbage.row_mut(4).fill(f64::NAN);
        assert!((mul_leading_rows(&a_garbage, &b) - want).amax() < 1e-12);
    }

    #[test]
    fn padded_factorisation_reads_the_leading_block_only() {
        let mut a = MatN::<5>::from_fn(|i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 1.5 + if i == j { 0.1 } else { 0.0 }
        });
        for i in 0..5 {
            a[(4, i)] = if i == 4 { 1.0 } else { 0.0 };
            a[(i, 4)] = a[(4, i)];
        }
        let full = Lu::new(&a).unwrap();
        let mut garbage = a;
        garbage.row_mut(4).fill(f64::NAN);
        garbage.column_mut(4).fill(f64::NAN);
        let mut padded = Lu::identity();
        assert!(padded.factor_padded(&garbage));
        let b = VecN::<5>::from_fn(|i, _| i as f64 - 1.5);
        assert!((padded.solve(&b) - full.solve(&b)).amax() < 1e-12);
        assert!((a * padded.solve(&b) - b).amax() < 1e-12);
        assert_eq!(padded.min_pivot_ratio, full.min_pivot_ratio);
        // A singular leading block is still refused.
        let mut singular = a;
        singular.row_mut(1).copy_from(&a.row(0));
        singular[(1, 4)] = 0.0;
        assert!(!padded.factor_padded(&singular));
    }

    #[test]
    fn solves_and_rejects_singular() {
        let a = MatN::<4>::from_fn(|i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 1.5 + if i == j { 0.1 } else { 0.0 }
        });
        let b = VecN::<4>::from_fn(|i, _| i as f64 + 0.5);
        let lu = Lu::new(&a).unwrap();
        let x = lu.solve(&b);
        assert!((a * x - b).amax() < 1e-12);
        let inv = lu.solve_mat(&MatN::<4>::identity());
        assert!((a * inv - MatN::<4>::identity()).amax() < 1e-12);
        let mut s = a;
        let r0 = s.row(0).into_owned();
        s.set_row(1, &r0);
        assert!(Lu::new(&s)
            .map(|l| l.min_pivot_ratio < 1e-14)
            .unwrap_or(true));
    }
}
