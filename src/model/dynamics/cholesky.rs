//! Fixed-size, allocation-free Cholesky factorisation and solves for symmetric positive definite
//! matrices (Golub & Van Loan, *Matrix Computations*, 4th ed., §4.2), and the algorithms' errors.

use crate::model::{MatN, VecN};
use thiserror::Error;

/// Failures of the numerical algorithms (not of the model).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DynamicsError {
    #[error("the mass matrix is not positive definite at this state (NaN or an invalid state?)")]
    /// M(q) is not positive definite.
    NotPositiveDefinite,
    #[error("the impact matrix is singular at this state")]
    /// The impact system is singular.
    SingularImpact,
    #[error(
        "the dynamics overflow at this state (q̈ is not finite: velocities or torques too large)"
    )]
    /// The result is not finite although the inputs were (an absurd state, q̇ = 1e200).
    NotFinite,
    #[error(
        "the decoupling matrix is singular at this state (the outputs cannot be steered here)"
    )]
    /// `A = ∂h/∂q M⁻¹ B` is singular (an observer in the outputs' space cannot form `Π_d`).
    SingularDecoupling,
    #[error(
        "the Kalman filter's innovation covariance is not positive definite (a NaN in its state?)"
    )]
    /// A Kalman filter's `H P Hᵀ + R` is not positive definite.
    CovarianceNotPositiveDefinite,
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
