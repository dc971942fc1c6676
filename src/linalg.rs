//! Small fixed-size dense linear algebra that nalgebra does not offer for generic `N`
//! (its LU needs type-level dimensions): LU with partial pivoting, allocation-free.

use crate::model::{MatN, VecN};

/// An LU factorisation `P A = L U` of an N×N matrix.
#[derive(Debug, Clone, Copy)]
pub struct Lu<const N: usize> {
    lu: MatN<N>,
    perm: [usize; N],
    /// Smallest |pivot| relative to the largest |entry| of A: a conditioning hint.
    pub min_pivot_ratio: f64,
}

impl<const N: usize> Lu<N> {
    /// Factorise; `None` if a pivot is exactly zero or not finite.
    pub fn new(a: &MatN<N>) -> Option<Self> {
        // Row-major working copy: the elimination runs along rows.
        let mut m = [[0.0; N]; N];
        let mut scale: f64 = 0.0;
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = a[(i, j)];
                scale = scale.max(v.abs());
            }
        }
        let mut perm: [usize; N] = std::array::from_fn(|i| i);
        let mut min_pivot = f64::INFINITY;
        for k in 0..N {
            let mut p = k;
            let mut best = m[k][k].abs();
            for (i, row) in m.iter().enumerate().skip(k + 1) {
                let v = row[k].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return None;
            }
            min_pivot = min_pivot.min(best);
            if p != k {
                m.swap(k, p);
                perm.swap(k, p);
            }
            let pivot_row = m[k];
            for row in m.iter_mut().skip(k + 1) {
                let f = row[k] / pivot_row[k];
                row[k] = f;
                for j in k + 1..N {
                    row[j] -= f * pivot_row[j];
                }
            }
        }
        Some(Lu {
            lu: MatN::<N>::from_fn(|i, j| m[i][j]),
            perm,
            min_pivot_ratio: if scale > 0.0 { min_pivot / scale } else { 0.0 },
        })
    }

    /// Solve `A x = b`.
    pub fn solve(&self, b: &VecN<N>) -> VecN<N> {
        let mut x = VecN::<N>::from_fn(|i, _| b[self.perm[i]]);
        for i in 0..N {
            for k in 0..i {
                x[i] -= self.lu[(i, k)] * x[k];
            }
        }
        for i in (0..N).rev() {
            for k in i + 1..N {
                x[i] -= self.lu[(i, k)] * x[k];
            }
            x[i] /= self.lu[(i, i)];
        }
        x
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

#[cfg(test)]
mod tests {
    use super::*;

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
