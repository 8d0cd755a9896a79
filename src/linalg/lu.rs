//! faer's sparse LU with symbolic reuse.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par};

use super::{CscPattern, LinearSolver, SingularPivot};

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
    /// Scratch of multi-column solves, and the number of columns it was sized for.
    mem_many: Option<(MemBuffer, usize)>,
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
            symbolic.solve_transpose_in_place_scratch::<f64>(1, Par::Seq),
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
        self.solve_one(b, false);
    }

    fn solve_transpose_in_place(&mut self, b: &mut [f64]) {
        self.solve_one(b, true);
    }

    fn solve_many_in_place(&mut self, b: &mut [f64], k: usize) {
        self.solve_many(b, k, false);
    }

    fn solve_transpose_many_in_place(&mut self, b: &mut [f64], k: usize) {
        self.solve_many(b, k, true);
    }
}

impl SparseLu {
    /// One right-hand side with the scratch of the analysis (no allocation): `A⁻¹b`, or `A⁻ᵀb`.
    fn solve_one(&mut self, b: &mut [f64], transpose: bool) {
        let (Some(symbolic), Some(mem), true) = (self.symbolic.as_ref(), self.mem.as_mut(), self.factored)
        else {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        };
        let lu = faer::sparse::linalg::lu::LuRef::new_unchecked(symbolic, &self.numeric);
        let n = b.len();
        let rhs = MatMut::from_column_major_slice_mut(b, n, 1);
        if transpose {
            lu.solve_transpose_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
        } else {
            lu.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
        }
    }

    /// `k` right-hand sides at once, with scratch grown (once) to `k` columns.
    fn solve_many(&mut self, b: &mut [f64], k: usize, transpose: bool) {
        if k == 0 {
            return;
        }
        let (Some(symbolic), true) = (self.symbolic.as_ref(), self.factored) else {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        };
        if self.mem_many.as_ref().is_none_or(|(_, cols)| *cols < k) {
            let req = StackReq::any_of(&[
                symbolic.solve_in_place_scratch::<f64>(k, Par::Seq),
                symbolic.solve_transpose_in_place_scratch::<f64>(k, Par::Seq),
            ]);
            self.mem_many = Some((MemBuffer::new(req), k));
        }
        let Some((mem, _)) = self.mem_many.as_mut() else {
            return;
        };
        let lu = faer::sparse::linalg::lu::LuRef::new_unchecked(symbolic, &self.numeric);
        let n = b.len() / k;
        let rhs = MatMut::from_column_major_slice_mut(&mut b[..n * k], n, k);
        if transpose {
            lu.solve_transpose_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
        } else {
            lu.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
        }
    }
}
