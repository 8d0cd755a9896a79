//! The linear-solve seam of the Newton iteration: `J · Δx = b` on a fixed sparsity pattern.
//!
//! The solver assembles the Jacobian's values in the order of a [`CscPattern`] (compressed sparse
//! columns), computed once per layout, and only sees [`LinearSolver`]:
//!
//! - [`LinearSolver::analyze`] does the symbolic work once per pattern (for the sparse LU: the
//!   fill-reducing column ordering and the elimination structure);
//! - [`LinearSolver::factor`] does the numeric factorization of new values on that pattern;
//! - [`LinearSolver::solve_in_place`] solves with the last factorization, as often as wanted (a
//!   chord step reuses it).
//!
//! Two factorizations sit behind it: [`DenseLu`], partial pivoting on a dense copy, fastest for
//! small systems, and [`SparseLu`], faer's sparse LU (COLAMD ordering, simplicial or supernodal by
//! faer's own flop estimate, partial pivoting), whose cost grows with the factor's nonzeros.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::{LdltError, LdltRegularization};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LdltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// A column of the matrix had no usable pivot: the unknown at `index` is not determined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SingularPivot {
    /// Column (unknown) without a pivot.
    pub index: usize,
}

/// The sparsity pattern of a square matrix in compressed sparse column form: the rows of column
/// `c` are `row_idx[col_ptr[c]..col_ptr[c + 1]]`, ascending, without duplicates.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CscPattern {
    /// Order of the matrix.
    pub n: usize,
    /// Column starts, `n + 1` entries.
    pub col_ptr: Vec<usize>,
    /// Row indices.
    pub row_idx: Vec<usize>,
}

impl CscPattern {
    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// The pattern of the given `(row, column)` pairs (duplicates merged), and for each pair its
    /// position in the value array. O(pairs · log pairs), done once per layout.
    pub fn from_pairs(n: usize, pairs: &[(usize, usize)]) -> (CscPattern, Vec<usize>) {
        let mut order: Vec<usize> = (0..pairs.len()).collect();
        order.sort_unstable_by_key(|&k| (pairs[k].1, pairs[k].0));
        let mut col_ptr = vec![0usize; n + 1];
        let mut row_idx = Vec::with_capacity(pairs.len());
        let mut slot = vec![0usize; pairs.len()];
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let (r, c) = pairs[k];
            if last != Some((r, c)) {
                row_idx.push(r);
                col_ptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[k] = row_idx.len() - 1;
        }
        for c in 0..n {
            col_ptr[c + 1] += col_ptr[c];
        }
        (CscPattern { n, col_ptr, row_idx }, slot)
    }
}

/// Solves square linear systems on a fixed pattern: analyze once, factor and solve repeatedly.
pub trait LinearSolver {
    /// Symbolic analysis of `pattern`. Must be called before [`Self::factor`] and again whenever
    /// the pattern changes.
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot>;
    /// Numeric factorization of `values`, given in the order of the analyzed pattern's entries.
    fn factor(&mut self, pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot>;
    /// Overwrites `b` with the solution of `A · x = b` for the last factored `A`.
    fn solve_in_place(&mut self, b: &mut [f64]);
}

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
}

/// faer's sparse LU: fill-reducing ordering and symbolic structure once per pattern
/// ([`LinearSolver::analyze`]), numeric refactorization per Newton step. Memory grows with the
/// factor's nonzeros; no n × n storage.
#[derive(Default)]
pub struct SparseLu {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    symbolic: Option<SymbolicLu<usize>>,
    numeric: NumericLu<usize, f64>,
    mem: Option<MemBuffer>,
    factored: bool,
}

impl std::fmt::Debug for SparseLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseLu")
            .field("n", &self.col_ptr.len().saturating_sub(1))
            .field("nnz", &self.row_idx.len())
            .field("factored", &self.factored)
            .finish()
    }
}

impl LinearSolver for SparseLu {
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot> {
        let n = pattern.n;
        self.col_ptr.clone_from(&pattern.col_ptr);
        self.row_idx.clone_from(&pattern.row_idx);
        self.factored = false;
        let a = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let symbolic =
            factorize_symbolic_lu(a, Default::default()).map_err(|_| SingularPivot { index: 0 })?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        self.mem = Some(MemBuffer::new(req));
        self.symbolic = Some(symbolic);
        Ok(())
    }

    fn factor(&mut self, pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot> {
        let n = pattern.n;
        self.factored = false;
        let (Some(symbolic), Some(mem)) = (self.symbolic.as_ref(), self.mem.as_mut()) else {
            return Err(SingularPivot { index: 0 });
        };
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let a = SparseColMatRef::new(sym, values);
        symbolic
            .factorize_numeric_lu(
                &mut self.numeric,
                a,
                Par::Seq,
                MemStack::new(mem),
                Default::default(),
            )
            .map_err(|e| match e {
                faer::sparse::linalg::LuError::SymbolicSingular { index } => SingularPivot { index },
                faer::sparse::linalg::LuError::Generic(_) => SingularPivot { index: 0 },
            })?;
        self.factored = true;
        Ok(())
    }

    fn solve_in_place(&mut self, b: &mut [f64]) {
        let (Some(symbolic), Some(mem), true) = (self.symbolic.as_ref(), self.mem.as_mut(), self.factored)
        else {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        };
        let lu = faer::sparse::linalg::lu::LuRef::new_unchecked(symbolic, &self.numeric);
        let n = b.len();
        let rhs = MatMut::from_column_major_slice_mut(b, n, 1);
        lu.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
    }
}

/// faer's sparse LDLᵀ (AMD ordering, no pivoting) of a **symmetric** matrix: only the lower
/// triangle of the values is read. About half the work and memory of [`SparseLu`]; the solver uses
/// it for the row-scaled symmetric Jacobian of grids without ratio unknowns, and falls back to the
/// LU when a pivot is zero (an indefinite or singular matrix).
#[derive(Default)]
pub struct SparseLdlt {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Position in the full pattern's values of each lower-triangle entry.
    take: Vec<usize>,
    lower: Vec<f64>,
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    mem: Option<MemBuffer>,
    factored: bool,
}

impl std::fmt::Debug for SparseLdlt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseLdlt")
            .field("n", &self.n)
            .field("nnz_lower", &self.row_idx.len())
            .field("nnz_factor", &self.l_values.len())
            .field("factored", &self.factored)
            .finish()
    }
}

impl LinearSolver for SparseLdlt {
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot> {
        let n = pattern.n;
        self.n = n;
        self.factored = false;
        self.col_ptr.clear();
        self.row_idx.clear();
        self.take.clear();
        self.col_ptr.push(0);
        for c in 0..n {
            for k in pattern.col_ptr[c]..pattern.col_ptr[c + 1] {
                if pattern.row_idx[k] >= c {
                    self.row_idx.push(pattern.row_idx[k]);
                    self.take.push(k);
                }
            }
            self.col_ptr.push(self.row_idx.len());
        }
        self.lower = vec![0.0; self.take.len()];
        let a = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let symbolic =
            factorize_symbolic_cholesky(a, Side::Lower, SymmetricOrdering::Amd, Default::default())
                .map_err(|_| SingularPivot { index: 0 })?;
        self.l_values = vec![0.0; symbolic.len_val()];
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        self.mem = Some(MemBuffer::new(req));
        self.symbolic = Some(symbolic);
        Ok(())
    }

    fn factor(&mut self, _pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot> {
        self.factored = false;
        let (Some(symbolic), Some(mem)) = (self.symbolic.as_ref(), self.mem.as_mut()) else {
            return Err(SingularPivot { index: 0 });
        };
        for (x, &k) in self.lower.iter_mut().zip(&self.take) {
            *x = values[k];
        }
        let n = self.n;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let a = SparseColMatRef::new(sym, &self.lower);
        symbolic
            .factorize_numeric_ldlt(
                &mut self.l_values,
                a,
                Side::Lower,
                LdltRegularization::default(),
                Par::Seq,
                MemStack::new(mem),
                Default::default(),
            )
            .map_err(|e| match e {
                LdltError::ZeroPivot { index } => SingularPivot { index },
            })?;
        self.factored = self.l_values.iter().all(|x| x.is_finite());
        if self.factored {
            Ok(())
        } else {
            Err(SingularPivot { index: 0 })
        }
    }

    fn solve_in_place(&mut self, b: &mut [f64]) {
        let (Some(symbolic), Some(mem), true) = (self.symbolic.as_ref(), self.mem.as_mut(), self.factored)
        else {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        };
        let ldlt = LdltRef::new(symbolic, &self.l_values);
        let n = b.len();
        let rhs = MatMut::from_column_major_slice_mut(b, n, 1);
        ldlt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// The full pattern of a dense matrix, with its values in pattern order.
    fn dense_pattern(a: &DMatrix<f64>) -> (CscPattern, Vec<f64>) {
        let n = a.nrows();
        let pairs: Vec<(usize, usize)> = (0..n).flat_map(|c| (0..n).map(move |r| (r, c))).collect();
        let (p, slot) = CscPattern::from_pairs(n, &pairs);
        let mut v = vec![0.0; p.nnz()];
        for (k, &(r, c)) in pairs.iter().enumerate() {
            v[slot[k]] += a[(r, c)];
        }
        (p, v)
    }

    fn solve_with(s: &mut dyn LinearSolver, a: &DMatrix<f64>, b: &[f64]) -> Result<Vec<f64>, SingularPivot> {
        let (p, v) = dense_pattern(a);
        s.analyze(&p)?;
        s.factor(&p, &v)?;
        let mut x = b.to_vec();
        s.solve_in_place(&mut x);
        Ok(x)
    }

    #[test]
    fn solves_a_pivoting_system() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        let x = [1.0, -2.0, 0.5];
        let b: Vec<f64> = (0..3).map(|r| (0..3).map(|c| a[(r, c)] * x[c]).sum()).collect();
        for s in [
            &mut DenseLu::default() as &mut dyn LinearSolver,
            &mut SparseLu::default(),
        ] {
            let got = solve_with(s, &a, &b).unwrap();
            for k in 0..3 {
                approx::assert_abs_diff_eq!(got[k], x[k], epsilon = 1e-14);
            }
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
            for s in [
                &mut DenseLu::default() as &mut dyn LinearSolver,
                &mut SparseLu::default(),
            ] {
                let x = solve_with(s, &a, &b).unwrap();
                let residual = (&a * nalgebra::DVector::from_column_slice(&x))
                    - nalgebra::DVector::from_column_slice(&b);
                assert!(residual.amax() < 1e-10, "n = {n}: residual {}", residual.amax());
                for k in 0..n {
                    approx::assert_relative_eq!(x[k], expect[k], max_relative = 1e-8, epsilon = 1e-10);
                }
            }
        }
    }

    #[test]
    fn ldlt_solves_a_symmetric_positive_definite_system() {
        let mut rng = crate::synthetic::SplitMix64::new(7);
        for n in [1usize, 3, 12, 30] {
            let b0 = DMatrix::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
            let a = &b0 * b0.transpose() + DMatrix::identity(n, n) * (n as f64);
            let x: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let b: Vec<f64> = (0..n).map(|r| (0..n).map(|c| a[(r, c)] * x[c]).sum()).collect();
            let got = solve_with(&mut SparseLdlt::default(), &a, &b).unwrap();
            for k in 0..n {
                approx::assert_abs_diff_eq!(got[k], x[k], epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn reports_the_dependent_column() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 1.0, 0.0, 1.0]);
        let err = solve_with(&mut DenseLu::default(), &a, &[1.0, 2.0, 3.0]).unwrap_err();
        assert_eq!(err, SingularPivot { index: 2 });
    }

    #[test]
    fn structurally_singular_sparse_matrix_is_an_error() {
        // Column 1 is empty.
        let p = CscPattern {
            n: 2,
            col_ptr: vec![0, 2, 2],
            row_idx: vec![0, 1],
        };
        let mut s = SparseLu::default();
        let r = s.analyze(&p).and_then(|_| s.factor(&p, &[1.0, 2.0]));
        assert!(r.is_err());
    }
}
