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
    tiny: Vec<f64>,
}

impl LinearSolver for DenseLu {
    fn solve_in_place(&mut self, a: &mut DMatrix<f64>, b: &mut [f64]) -> Result<(), SingularPivot> {
        let n = b.len();
        debug_assert_eq!(a.nrows(), n);
        debug_assert_eq!(a.ncols(), n);
        self.perm.clear();
        self.perm.extend(0..n);
        // A pivot this small relative to its own column's original entries is numerical noise:
        // the column depends on the others. (Relative to the column, not the whole matrix, so
        // that a weakly connected bus with tiny conductances is not mistaken for a singular one.)
        self.tiny.clear();
        let noise = f64::EPSILON * (n.max(1) as f64) * 16.0;
        self.tiny.extend(
            a.column_iter()
                .map(|c| noise * c.iter().fold(0.0_f64, |m, x| m.max(x.abs()))),
        );
        // Column-major storage: element (r, c) is at c·n + r, so every inner loop below runs down
        // a column, contiguously.
        let m = a.as_mut_slice();
        for k in 0..n {
            let col_k = k * n;
            let (mut p, mut best) = (k, m[col_k + k].abs());
            for r in k + 1..n {
                let v = m[col_k + r].abs();
                if v > best {
                    best = v;
                    p = r;
                }
            }
            if best <= self.tiny[k] || best.is_nan() {
                return Err(SingularPivot { index: k });
            }
            if p != k {
                for c in 0..n {
                    m.swap(c * n + p, c * n + k);
                }
                b.swap(p, k);
                self.perm.swap(p, k);
            }
            // Multipliers l_rk = a_rk / a_kk, stored in place of the eliminated entries.
            let inv = 1.0 / m[col_k + k];
            for r in k + 1..n {
                m[col_k + r] *= inv;
            }
            let (left, right) = m.split_at_mut((k + 1) * n);
            let l = &left[col_k + k + 1..col_k + n];
            for col in right.chunks_exact_mut(n) {
                let u = col[k];
                if u != 0.0 {
                    for (x, &lr) in col[k + 1..].iter_mut().zip(l) {
                        *x -= lr * u;
                    }
                }
            }
            let bk = b[k];
            if bk != 0.0 {
                for (x, &lr) in b[k + 1..].iter_mut().zip(l) {
                    *x -= lr * bk;
                }
            }
        }
        // Back substitution on U, column by column.
        for k in (0..n).rev() {
            let col = &m[k * n..k * n + n];
            b[k] /= col[k];
            let bk = b[k];
            if bk != 0.0 {
                for (x, &u) in b[..k].iter_mut().zip(&col[..k]) {
                    *x -= u * bk;
                }
            }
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
    fn agrees_with_nalgebra_on_random_systems() {
        let mut rng = crate::synthetic::SplitMix64::new(99);
        for n in [1usize, 2, 5, 17, 40] {
            let a = DMatrix::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let expect = a
                .clone()
                .lu()
                .solve(&nalgebra::DVector::from_column_slice(&b))
                .unwrap();
            let (mut a2, mut x) = (a.clone(), b.clone());
            DenseLu::default().solve_in_place(&mut a2, &mut x).unwrap();
            let residual =
                (&a * nalgebra::DVector::from_column_slice(&x)) - nalgebra::DVector::from_column_slice(&b);
            assert!(residual.amax() < 1e-10, "n = {n}: residual {}", residual.amax());
            for k in 0..n {
                approx::assert_relative_eq!(x[k], expect[k], max_relative = 1e-8, epsilon = 1e-10);
            }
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
