//! faer's sparse LDLᵀ for symmetric matrices.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::{LdltError, LdltRegularization};
use faer::perm::PermRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LdltRef, SymbolicCholesky, SymmetricOrdering,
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
    factored: bool,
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
