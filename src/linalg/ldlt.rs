//! faer's sparse LDLᵀ for symmetric matrices.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::{LdltError, LdltRegularization};
use faer::perm::PermRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LdltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

use super::{CscPattern, LinearSolver, SingularPivot};

/// faer's sparse LDLᵀ (AMD ordering, no pivoting) of a **symmetric** matrix: only the lower
/// triangle of the values is read. About half the work and memory of [`super::SparseLu`]; the solver uses
/// it for the row-scaled symmetric Jacobian of grids without ratio unknowns, and falls back to the
/// LU when a pivot is zero (an indefinite or singular matrix).
#[derive(Default)]
pub struct SparseLdlt {
    n: usize,
    /// The lower triangle's pattern, checked once when analyzed (each factorization then takes
    /// a view of it without checking it again).
    lower_pattern: Option<SymbolicSparseColMat<usize>>,
    /// Position in the full pattern's values of each lower-triangle entry.
    take: Vec<usize>,
    lower: Vec<f64>,
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    mem: Option<MemBuffer>,
    /// Scratch of multi-column solves, and the number of columns it was sized for.
    mem_many: Option<(MemBuffer, usize)>,
    /// A simplicial factor's structure for the one-column solve: `L`'s column pointers and row
    /// indices (each column's diagonal first, where the factorization keeps `D`), the fill-reducing
    /// permutation and its inverse, and the permuted right-hand side; empty for a supernodal one.
    simplicial: Simplicial,
    factored: bool,
}

/// See [`SparseLdlt::simplicial`].
#[derive(Debug, Default)]
struct Simplicial {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    fwd: Vec<usize>,
    inv: Vec<usize>,
    work: Vec<f64>,
}

impl Simplicial {
    /// `x ← A⁻¹ x` with `A = Pᵀ L D Lᵀ P` from `L` and `D` in `values`, in faer's order of
    /// operations (so the result is its simplicial solve's, bit for bit): `y = P x`; `L y' = y`
    /// column by column; `Lᵀ z = D⁻¹ y'` from the last column, each column's products summed from
    /// its last entry; `x = Pᵀ z`. O(n + nnz(L)), no allocation.
    fn solve(&mut self, values: &[f64], x: &mut [f64]) {
        let Simplicial {
            col_ptr,
            row_idx,
            fwd,
            inv,
            work,
        } = self;
        for (w, &f) in work.iter_mut().zip(fwd.iter()) {
            *w = x[f];
        }
        for j in 0..work.len() {
            let (start, end) = (col_ptr[j], col_ptr[j + 1]);
            let xj = work[j];
            // The diagonal (D) first, then the column's entries below it.
            for (&i, &l) in row_idx[start + 1..end].iter().zip(&values[start + 1..end]) {
                work[i] -= l * xj;
            }
        }
        for j in (0..work.len()).rev() {
            let (start, end) = (col_ptr[j], col_ptr[j + 1]);
            let mut acc = 0.0;
            for (&i, &l) in row_idx[start + 1..end].iter().zip(&values[start + 1..end]).rev() {
                acc += l * work[i];
            }
            work[j] = work[j] * values[start].recip() - acc;
        }
        for (xi, &v) in x.iter_mut().zip(inv.iter()) {
            *xi = work[v];
        }
    }
}

impl std::fmt::Debug for SparseLdlt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseLdlt")
            .field("n", &self.n)
            .field("nnz_lower", &self.take.len())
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
        self.symbolic = None;
        self.mem_many = None;
        // The lower triangle (the previous analysis's vectors reused).
        let (mut col_ptr, mut row_idx) = match self.lower_pattern.take() {
            Some(p) => {
                let (_, _, col_ptr, _, row_idx) = p.into_parts();
                (col_ptr, row_idx)
            }
            None => (Vec::new(), Vec::new()),
        };
        col_ptr.clear();
        row_idx.clear();
        self.take.clear();
        col_ptr.reserve(n + 1);
        row_idx.reserve(pattern.nnz());
        self.take.reserve(pattern.nnz());
        col_ptr.push(0);
        for c in 0..n {
            let range = pattern.col_ptr[c]..pattern.col_ptr[c + 1];
            for (k, &r) in range.clone().zip(&pattern.row_idx[range]) {
                if r >= c {
                    row_idx.push(r);
                    self.take.push(k);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let nnz_lower = row_idx.len();
        self.lower = vec![0.0; nnz_lower];
        let lower = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        // AMD on the lower triangle, which is sorted: `amd::order` orders the pattern of
        // `A + Aᵀ` as given, without `amd::order_maybe_unsorted`'s sorting copy (the ordering
        // faer's `SymmetricOrdering::Amd` computes through it, of the upper triangle).
        let mut perm = vec![0usize; n];
        let mut perm_inv = vec![0usize; n];
        let mut amd_mem = MemBuffer::new(amd::order_scratch::<usize>(n, nnz_lower));
        amd::order(
            &mut perm,
            &mut perm_inv,
            lower.as_ref(),
            amd::Control::default(),
            MemStack::new(&mut amd_mem),
        )
        .map_err(|_| SingularPivot { index: 0 })?;
        let symbolic = factorize_symbolic_cholesky(
            lower.as_ref(),
            Side::Lower,
            SymmetricOrdering::Custom(PermRef::new_checked(&perm, &perm_inv, n)),
            Default::default(),
        )
        .map_err(|_| SingularPivot { index: 0 })?;
        self.lower_pattern = Some(lower);
        self.l_values = vec![0.0; symbolic.len_val()];
        let simplicial = &mut self.simplicial;
        for v in [
            &mut simplicial.col_ptr,
            &mut simplicial.row_idx,
            &mut simplicial.fwd,
            &mut simplicial.inv,
        ] {
            v.clear();
        }
        simplicial.work.clear();
        if let SymbolicCholeskyRaw::Simplicial(l) = symbolic.raw() {
            let factor = l.factor();
            simplicial.col_ptr.extend_from_slice(factor.col_ptr());
            simplicial.row_idx.extend_from_slice(factor.row_idx());
            match symbolic.perm() {
                Some(p) => {
                    let (fwd, inv) = p.arrays();
                    simplicial.fwd.extend_from_slice(fwd);
                    simplicial.inv.extend_from_slice(inv);
                }
                None => {
                    simplicial.fwd.extend(0..n);
                    simplicial.inv.extend(0..n);
                }
            }
            simplicial.work.resize(n, 0.0);
        }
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
        let (Some(symbolic), Some(mem), Some(lower)) = (
            self.symbolic.as_ref(),
            self.mem.as_mut(),
            self.lower_pattern.as_ref(),
        ) else {
            return Err(SingularPivot { index: 0 });
        };
        for (x, &k) in self.lower.iter_mut().zip(&self.take) {
            *x = values[k];
        }
        let a = SparseColMatRef::new(lower.as_ref(), &self.lower);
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
        // A simplicial factor of this size: the plain loops (faer's solve for any number of
        // columns costs several times as much per entry for one).
        if self.simplicial.work.len() == b.len() && self.simplicial.col_ptr.len() == b.len() + 1 {
            self.simplicial.solve(&self.l_values, b);
            return;
        }
        let ldlt = LdltRef::new(symbolic, &self.l_values);
        let n = b.len();
        let rhs = MatMut::from_column_major_slice_mut(b, n, 1);
        ldlt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
    }

    fn solve_transpose_in_place(&mut self, b: &mut [f64]) {
        // The matrix is symmetric.
        self.solve_in_place(b);
    }

    fn solve_many_in_place(&mut self, b: &mut [f64], k: usize) {
        if k == 0 {
            return;
        }
        let (Some(symbolic), true) = (self.symbolic.as_ref(), self.factored) else {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        };
        if self.mem_many.as_ref().is_none_or(|(_, cols)| *cols < k) {
            let req = symbolic.solve_in_place_scratch::<f64>(k, Par::Seq);
            self.mem_many = Some((MemBuffer::new(req), k));
        }
        let Some((mem, _)) = self.mem_many.as_mut() else {
            return;
        };
        let ldlt = LdltRef::new(symbolic, &self.l_values);
        let n = b.len() / k;
        let rhs = MatMut::from_column_major_slice_mut(&mut b[..n * k], n, k);
        ldlt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
    }

    fn solve_transpose_many_in_place(&mut self, b: &mut [f64], k: usize) {
        // The matrix is symmetric.
        self.solve_many_in_place(b, k);
    }
}
