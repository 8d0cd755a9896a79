//! Dense LU with partial pivoting, for small systems.

use super::{CscPattern, LinearSolver, SingularPivot};

/// Dense LU factorization with partial (row) pivoting, in place on a dense copy of the values,
/// allocation-free after the first factorization of a given size.
#[derive(Debug, Default, Clone)]
pub struct DenseLu {
    n: usize,
    /// Column-major n × n: L below the diagonal (unit diagonal implied), U on and above.
    a: Vec<f64>,
    /// Row exchanged with row k at step k.
    swaps: Vec<usize>,
    tiny: Vec<f64>,
}

impl LinearSolver for DenseLu {
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot> {
        self.n = pattern.n;
        self.a.clear();
        self.a.resize(pattern.n * pattern.n, 0.0);
        self.swaps.clear();
        self.swaps.resize(pattern.n, 0);
        self.tiny.clear();
        self.tiny.resize(pattern.n, 0.0);
        Ok(())
    }

    fn factor(&mut self, pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot> {
        let n = self.n;
        debug_assert_eq!(pattern.n, n);
        self.a.iter_mut().for_each(|x| *x = 0.0);
        // A pivot this small relative to its own column's original entries is numerical noise:
        // the column depends on the others. (Relative to the column, not the whole matrix, so
        // that a weakly connected bus with tiny conductances is not mistaken for a singular one.)
        let noise = f64::EPSILON * (n.max(1) as f64) * 16.0;
        for c in 0..n {
            let mut big = 0.0_f64;
            let range = pattern.col_ptr[c]..pattern.col_ptr[c + 1];
            for (&r, &x) in pattern.row_idx[range.clone()].iter().zip(&values[range]) {
                self.a[c * n + r] = x;
                big = big.max(x.abs());
            }
            self.tiny[c] = noise * big;
        }
        // Column-major storage: element (r, c) is at c·n + r, so every inner loop below runs down
        // a column, contiguously.
        let m = &mut self.a;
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
            self.swaps[k] = p;
            if p != k {
                for c in 0..n {
                    m.swap(c * n + p, c * n + k);
                }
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
        }
        Ok(())
    }

    fn solve_in_place(&mut self, b: &mut [f64]) {
        let n = self.n;
        let m = &self.a;
        // P·b: the row exchanges in the order they were made (whole rows were exchanged, so L is
        // that of P·A = L·U).
        for k in 0..n {
            b.swap(k, self.swaps[k]);
        }
        // Forward substitution on L (unit diagonal), column by column.
        for k in 0..n {
            let bk = b[k];
            if bk != 0.0 {
                let l = &m[k * n + k + 1..k * n + n];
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
    }

    fn solve_transpose_in_place(&mut self, b: &mut [f64]) {
        // Aᵀ = Uᵀ·Lᵀ·P: forward on Uᵀ, backward on Lᵀ, then the row exchanges undone in reverse.
        let n = self.n;
        let m = &self.a;
        for k in 0..n {
            let col = &m[k * n..k * n + n];
            let dot: f64 = col[..k].iter().zip(&b[..k]).map(|(u, y)| u * y).sum();
            b[k] = (b[k] - dot) / col[k];
        }
        for k in (0..n).rev() {
            let col = &m[k * n..k * n + n];
            let dot: f64 = col[k + 1..].iter().zip(&b[k + 1..]).map(|(l, z)| l * z).sum();
            b[k] -= dot;
        }
        for k in (0..n).rev() {
            b.swap(k, self.swaps[k]);
        }
    }
}
