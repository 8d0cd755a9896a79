//! The linear-solve seam of the Newton iteration: `J · Δx = b`.
//!
//! The solver only sees [`LinearSolver`]; [`DenseLu`] is the dense LU with partial pivoting used
//! today. A sparse factorization for large grids can be added behind the same trait.

use nalgebra::DMatrix;

/// A column of the matrix had no usable pivot: the unknown at `index` is not determined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SingularPivot {
    /// Column (unknown) without a pivot.
    pub index: usize,
}

/// Solves square linear systems in place.
pub trait LinearSolver {
    /// Overwrites `b` with the solution of `a · x = b`. `a` may be destroyed (it is workspace).
    fn solve_in_place(&mut self, a: &mut DMatrix<f64>, b: &mut [f64]) -> Result<(), SingularPivot>;
}

/// Dense LU factorization with partial (row) pivoting, in place and allocation-free after the
/// first call of a given size.
#[derive(Debug, Default, Clone)]
pub struct DenseLu {
    perm: Vec<usize>,
}

impl LinearSolver for DenseLu {
    fn solve_in_place(&mut self, a: &mut DMatrix<f64>, b: &mut [f64]) -> Result<(), SingularPivot> {
        let n = b.len();
        debug_assert_eq!(a.nrows(), n);
        debug_assert_eq!(a.ncols(), n);
        self.perm.clear();
        self.perm.extend(0..n);
        // A pivot this small relative to the matrix is numerical noise: the column is dependent.
        let scale = a.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let tiny = scale * f64::EPSILON * (n.max(1) as f64) * 16.0;
        for k in 0..n {
            let (mut p, mut best) = (k, a[(k, k)].abs());
            for r in k + 1..n {
                let v = a[(r, k)].abs();
                if v > best {
                    best = v;
                    p = r;
                }
            }
            if best <= tiny || best.is_nan() {
                return Err(SingularPivot { index: k });
            }
            if p != k {
                a.swap_rows(p, k);
                b.swap(p, k);
                self.perm.swap(p, k);
            }
            let pivot = a[(k, k)];
            for r in k + 1..n {
                let factor = a[(r, k)] / pivot;
                if factor != 0.0 {
                    a[(r, k)] = factor;
                    for c in k + 1..n {
                        let u = a[(k, c)];
                        a[(r, c)] -= factor * u;
                    }
                    b[r] -= factor * b[k];
                }
            }
        }
        // Back substitution on U.
        for k in (0..n).rev() {
            let mut s = b[k];
            for c in k + 1..n {
                s -= a[(k, c)] * b[c];
            }
            b[k] = s / a[(k, k)];
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_pivoting_system() {
        let mut a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        let a0 = a.clone();
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3).map(|r| (0..3).map(|c| a0[(r, c)] * x[c]).sum()).collect();
        DenseLu::default().solve_in_place(&mut a, &mut b).unwrap();
        for k in 0..3 {
            approx::assert_abs_diff_eq!(b[k], x[k], epsilon = 1e-14);
        }
    }

    #[test]
    fn reports_the_dependent_column() {
        let mut a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 1.0, 0.0, 1.0]);
        let mut b = vec![1.0, 2.0, 3.0];
        let err = DenseLu::default().solve_in_place(&mut a, &mut b).unwrap_err();
        assert_eq!(err, SingularPivot { index: 2 });
    }
}
