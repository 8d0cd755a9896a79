//! A factorization corrected for a change in a few of its matrix's rows (Woodbury's identity),
//! so that a matrix close to one already factored is solved without a factorization of its own.
//!
//! Let `M` be factored and `M' = M + E_R·D`: the rows `R` (`k` of them) of `M'` differ from
//! `M`'s by the rows of `D` (`k × m`, sparse), and `E_R` holds the columns of the identity at
//! `R`. With `W = M⁻¹·E_R` (`k` solves with `M`) and the `k × k` matrix `C = I_k + D·W`,
//!
//! ```text
//! M'⁻¹·b = y − W·C⁻¹·(D·y),   y = M⁻¹·b        (Sherman–Morrison–Woodbury)
//! ```
//!
//! so each solve with `M'` is one solve with `M` and `O(k·m)` more work. `M'` is singular
//! exactly when `C` is. The N-1 screen uses it: a line outage changes the Jacobian at the base
//! case's solution in the rows of the line's two ends only.

use super::{CscPattern, DenseLu, LinearSolver};

/// The correction of a factored `M` for a matrix `M'` that differs from it in at most
/// [`RowUpdate::MAX_ROWS`] rows. Made by [`RowUpdate::prepare`]; solves with
/// [`RowUpdate::solve_in_place`]. Its buffers are reused from one preparation to the next.
#[derive(Debug, Default)]
pub struct RowUpdate {
    /// The positions (in pattern order) of the entries that differ.
    changed: Vec<usize>,
    /// The rows `R` that differ, in order of discovery.
    rows: Vec<usize>,
    /// `D` by rows: row `i`'s entries at `d_ptr[i]..d_ptr[i+1]` of `d_col` and `d_val`.
    d_ptr: Vec<usize>,
    d_col: Vec<usize>,
    d_val: Vec<f64>,
    /// `W = M⁻¹·E_R`, column-major `m × k`.
    w: Vec<f64>,
    /// The LU of `C = I + D·W`.
    c: DenseLu,
    /// `D·y`, then `C⁻¹·D·y`.
    z: Vec<f64>,
}

impl RowUpdate {
    /// The most rows a correction is made for (beyond them a factorization is the better buy).
    pub const MAX_ROWS: usize = 8;

    /// The most entries that may differ.
    const MAX_ENTRIES: usize = 64 * Self::MAX_ROWS;

    /// Prepares the correction of `base`, factored for the values `reference`, for the matrix of
    /// the values `values` (both in `pattern`'s order). False, with the correction unusable,
    /// when more than [`Self::MAX_ROWS`] rows differ or `M'` is singular or not finite.
    pub fn prepare(
        &mut self,
        pattern: &CscPattern,
        reference: &[f64],
        values: &[f64],
        base: &mut dyn LinearSolver,
    ) -> bool {
        let m = pattern.n;
        if reference.len() != values.len() || values.len() != pattern.nnz() {
            return false;
        }
        // The entries that differ (exactly: an unchanged row is computed by the same
        // operations), in one pass; a row has at most a few dozen entries.
        self.changed.clear();
        for (e, (&a, &b)) in reference.iter().zip(values).enumerate() {
            if a.to_bits() != b.to_bits() {
                if self.changed.len() == Self::MAX_ENTRIES {
                    return false;
                }
                self.changed.push(e);
            }
        }
        // Their rows, and D by rows: `changed` is in column order, so each row's entries are too.
        self.rows.clear();
        for &e in &self.changed {
            let r = pattern.row_idx[e];
            if !self.rows.contains(&r) {
                if self.rows.len() == Self::MAX_ROWS {
                    return false;
                }
                self.rows.push(r);
            }
        }
        let k = self.rows.len();
        self.d_ptr.clear();
        self.d_col.clear();
        self.d_val.clear();
        self.d_ptr.push(0);
        for &r in &self.rows {
            for &e in self.changed.iter().filter(|&&e| pattern.row_idx[e] == r) {
                // The column of entry e: the last column starting at or before it.
                let c = pattern.col_ptr.partition_point(|&p| p <= e) - 1;
                self.d_col.push(c);
                self.d_val.push(values[e] - reference[e]);
            }
            self.d_ptr.push(self.d_col.len());
        }
        // W = M⁻¹·E_R.
        self.w.clear();
        self.w.resize(m * k, 0.0);
        for (j, &r) in self.rows.iter().enumerate() {
            self.w[j * m + r] = 1.0;
        }
        base.solve_many_in_place(&mut self.w, k);
        if !self.w.iter().all(|x| x.is_finite()) {
            return false;
        }
        // C = I + D·W, and the magnitude of the terms of each column (a pivot below round-off of
        // that is a singular M').
        if self.c.n() != k {
            self.c = DenseLu::of_order(k);
        }
        let mut scale = [0.0_f64; Self::MAX_ROWS];
        let cm = self.c.zeroed_matrix();
        for i in 0..k {
            let mut magnitude = [0.0_f64; Self::MAX_ROWS];
            for e in self.d_ptr[i]..self.d_ptr[i + 1] {
                let (col, d) = (self.d_col[e], self.d_val[e]);
                for j in 0..k {
                    let t = d * self.w[j * m + col];
                    cm[j * k + i] += t;
                    magnitude[j] += t.abs();
                }
            }
            cm[i * k + i] += 1.0;
            magnitude[i] += 1.0;
            for j in 0..k {
                scale[j] = scale[j].max(magnitude[j]);
            }
        }
        self.z.clear();
        self.z.resize(k, 0.0);
        self.c.factor_filled_with_scale(&scale[..k]).is_ok()
    }

    /// Overwrites `b` with `M'⁻¹·b`, `base` the factorization [`Self::prepare`] was given.
    pub fn solve_in_place(&mut self, base: &mut dyn LinearSolver, b: &mut [f64]) {
        base.solve_in_place(b);
        let (k, m) = (self.rows.len(), b.len());
        if k == 0 {
            return;
        }
        for (i, z) in self.z.iter_mut().enumerate() {
            *z = (self.d_ptr[i]..self.d_ptr[i + 1])
                .map(|e| self.d_val[e] * b[self.d_col[e]])
                .sum();
        }
        self.c.solve_in_place(&mut self.z);
        for (j, &z) in self.z.iter().enumerate() {
            for (x, &w) in b.iter_mut().zip(&self.w[j * m..(j + 1) * m]) {
                *x -= w * z;
            }
        }
    }

    /// The rows corrected by the last [`Self::prepare`].
    pub fn rows(&self) -> &[usize] {
        &self.rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::SplitMix64;
    use crate::linalg::SparseLdlt;
    use nalgebra::{DMatrix, DVector};

    /// A sparse symmetric positive definite matrix (a weighted path and a few chords plus a
    /// diagonal), its pattern and values.
    fn matrix(rng: &mut SplitMix64, n: usize) -> (CscPattern, Vec<(usize, usize)>, DMatrix<f64>) {
        let mut a = DMatrix::zeros(n, n);
        let mut edges: Vec<(usize, usize)> = (1..n).map(|i| (i - 1, i)).collect();
        edges.extend((0..n / 3).map(|i| (i, (i * 7 + 3) % n)).filter(|(i, j)| i != j));
        for &(i, j) in &edges {
            let g = rng.uniform(0.5, 2.0);
            a[(i, i)] += g;
            a[(j, j)] += g;
            a[(i, j)] -= g;
            a[(j, i)] -= g;
        }
        for i in 0..n {
            a[(i, i)] += rng.uniform(0.1, 0.5);
        }
        let pairs: Vec<(usize, usize)> = (0..n)
            .flat_map(|c| (0..n).map(move |r| (r, c)))
            .filter(|&(r, c)| a[(r, c)] != 0.0)
            .collect();
        let (p, _) = CscPattern::from_pairs(n, &pairs);
        (p, pairs, a)
    }

    fn values(p: &CscPattern, a: &DMatrix<f64>) -> Vec<f64> {
        (0..p.n)
            .flat_map(|c| (p.col_ptr[c]..p.col_ptr[c + 1]).map(move |e| (p.row_idx[e], c)))
            .map(|(r, c)| a[(r, c)])
            .collect()
    }

    /// [`matrix`], its values, and their LDLᵀ.
    fn factored(rng: &mut SplitMix64, n: usize) -> (CscPattern, DMatrix<f64>, Vec<f64>, SparseLdlt) {
        let (p, _, a) = matrix(rng, n);
        let v = values(&p, &a);
        let mut base = SparseLdlt::default();
        base.analyze(&p).unwrap();
        base.factor(&p, &v).unwrap();
        (p, a, v, base)
    }

    #[test]
    fn a_row_change_is_solved_as_by_its_own_factorization() {
        let mut rng = SplitMix64::new(11);
        let n = 40;
        let (p, a, base_values, mut base) = factored(&mut rng, n);
        let mut update = RowUpdate::default();
        for (rows, expect) in [
            (vec![], true),
            (vec![3usize], true),
            (vec![5, 6, 20], true),
            ((0..9).collect(), false),
        ] {
            // Change the existing entries of those rows (not symmetric any more: Woodbury does
            // not need it).
            let mut b = a.clone();
            for &r in &rows {
                for c in 0..n {
                    if b[(r, c)] != 0.0 {
                        b[(r, c)] *= rng.uniform(0.5, 1.5);
                    }
                }
            }
            let changed = values(&p, &b);
            assert_eq!(
                update.prepare(&p, &base_values, &changed, &mut base),
                expect,
                "{rows:?}"
            );
            if !expect {
                continue;
            }
            assert_eq!(update.rows().len(), rows.len());
            let rhs: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut x = rhs.clone();
            update.solve_in_place(&mut base, &mut x);
            let want = b.clone().lu().solve(&DVector::from_column_slice(&rhs)).unwrap();
            for i in 0..n {
                approx::assert_abs_diff_eq!(x[i], want[i], epsilon = 1e-11);
            }
        }
    }

    #[test]
    fn a_change_that_makes_the_matrix_singular_is_refused() {
        let mut rng = SplitMix64::new(3);
        let n = 12;
        let (p, a, base_values, mut base) = factored(&mut rng, n);
        // Row 4 zeroed: M' is singular, and so is C.
        let mut b = a.clone();
        for c in 0..n {
            b[(4, c)] = 0.0;
        }
        let changed: Vec<f64> = values(&p, &b);
        let mut update = RowUpdate::default();
        assert!(!update.prepare(&p, &base_values, &changed, &mut base));
    }
}
