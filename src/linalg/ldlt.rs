//! Sparse LDLᵀ for symmetric matrices: faer's AMD ordering, then a simplicial factorization of
//! our own in faer's order of operations (bit for bit faer's simplicial LDLᵀ), or faer's
//! supernodal one when faer would choose it (a factor dense enough for blocks to pay).
//!
//! The simplicial factorization is faer's up-looking one. With `C = P A Pᵀ` (upper triangle) and
//! `L D Lᵀ = C`, row `k` of `L` is found from column `k` of `C`:
//!
//! ```text
//! x = C[..=k, k]                                  (scattered)
//! for j in reach(k):                              (the columns j < k with L_kj ≠ 0)
//!     L_kj = x_j / D_j;   x_i −= L_ij · x_j for the rows i < k of column j;   D_k −= L_kj · x_j
//! D_k = x_k − Σ …
//! ```
//!
//! where `reach(k)` is the set of nodes on the elimination-tree paths from the rows `i < k` of
//! `C[:, k]` up to `k` ("ereach"). faer recomputes `C` (a permuted copy of the matrix) and every
//! `reach(k)` in each numeric factorization; here both are computed once, in the analysis, as
//! what the numeric pass needs: the position in the caller's value array of each entry of `C`,
//! and each `reach(k)` in faer's order with the position of `L_kj` in the factor. The order of
//! `reach(k)` fixes the order of the subtractions, so it is faer's, and the factor is faer's to
//! the bit.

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

/// faer's threshold on `flops / nnz(L)` of the factorization above which its symbolic analysis
/// goes supernodal (`SupernodalThreshold::AUTO` × faer's `CHOLESKY_SUPERNODAL_RATIO_FACTOR`); the
/// same choice is made here.
const SUPERNODAL_FLOPS_PER_ENTRY: f64 = 1.0 * 40.0;

/// Sparse LDLᵀ (AMD ordering, no pivoting) of a **symmetric** matrix: only the lower triangle of
/// the values is read. About half the work and memory of [`super::SparseLu`]; the solver uses it
/// for the row-scaled symmetric Jacobian of grids without ratio unknowns, and falls back to the
/// LU when a pivot is zero (an indefinite or singular matrix). Simplicial (the module's own, faer's
/// to the bit) or supernodal (faer's), as faer would choose.
#[derive(Default)]
pub struct SparseLdlt {
    n: usize,
    /// The factor's values: for the simplicial factor, `L` column by column, each column's `D`
    /// first (see [`Simplicial`]); for the supernodal one, faer's layout.
    l_values: Vec<f64>,
    /// The simplicial factor's structure (empty when the factor is supernodal or not analyzed).
    simplicial: Simplicial,
    /// faer's supernodal factorization, when the factor is dense enough for it.
    supernodal: Option<Box<Supernodal>>,
    factored: bool,
}

/// faer's sparse LDLᵀ with its own (supernodal) symbolic analysis.
struct Supernodal {
    /// The lower triangle's pattern, checked once when analyzed (each factorization then takes
    /// a view of it without checking it again).
    lower_pattern: SymbolicSparseColMat<usize>,
    /// Position in the full pattern's values of each lower-triangle entry.
    take: Vec<usize>,
    lower: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    mem: MemBuffer,
    /// Scratch of multi-column solves, and the number of columns it was sized for.
    mem_many: Option<(MemBuffer, usize)>,
}

/// The structure of a simplicial factor `A = Pᵀ L D Lᵀ P` and what its numeric factorization
/// and solves need, computed once by [`Simplicial::analyze`].
#[derive(Debug, Default)]
struct Simplicial {
    /// `C = P A Pᵀ`'s upper triangle, column `k` at `c_entries[c_ptr[k]..c_ptr[k + 1]]`: the row
    /// and the position of the value in the caller's value array, in the order faer's permutation
    /// (`permute_self_adjoint_to_unsorted`) lays it out.
    c_ptr: Vec<usize>,
    c_entries: Vec<(usize, usize)>,
    /// `reach(k)` at `reach[reach_ptr[k]..reach_ptr[k + 1]]`: each column `j < k` with
    /// `L_kj ≠ 0`, in faer's ereach order, with the position of `L_kj` in the values.
    reach_ptr: Vec<usize>,
    reach: Vec<(usize, usize)>,
    /// `L`'s column pointers and row indices, each column's diagonal first (where the values keep
    /// `D`), the rows below it ascending.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// The fill-reducing permutation (`fwd[new] = old`) and its inverse.
    fwd: Vec<usize>,
    inv: Vec<usize>,
    /// The permuted right-hand side of a solve.
    work: Vec<f64>,
    /// The permuted right-hand sides of a solve of up to [`BLOCK`] columns, interleaved (row `i`
    /// of column `c` at `i · B + c`); allocated by the first solve of several columns.
    work_many: Vec<f64>,
    /// The numeric factorization's accumulator (`x` above), zero between rows.
    x: Vec<f64>,
}

/// The lower triangle of `pattern` (rows `r ≥ c` of each column, ascending) and the position of
/// each of its entries in `pattern`'s values.
fn lower_triangle(pattern: &CscPattern) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let n = pattern.n;
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(pattern.nnz());
    let mut take = Vec::with_capacity(pattern.nnz());
    col_ptr.push(0);
    for c in 0..n {
        let range = pattern.col_ptr[c]..pattern.col_ptr[c + 1];
        for (k, &r) in range.clone().zip(&pattern.row_idx[range]) {
            if r >= c {
                row_idx.push(r);
                take.push(k);
            }
        }
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx, take)
}

/// The columns a multi-column solve takes at once (as faer's simplicial solve does): the factor's
/// indices and values are read once per block.
const BLOCK: usize = 4;

impl Simplicial {
    /// The permuted upper triangle `C`, the elimination tree's reaches and `L`'s structure of the
    /// matrix whose lower triangle is `lower` (`take`: each entry's position in the caller's
    /// values), ordered by `fwd`/`inv`. Returns `flops / nnz(L)` as faer estimates it for the
    /// simplicial/supernodal choice; the caller discards the analysis when it goes supernodal.
    /// O(nnz(A) + nnz(L)).
    fn analyze(
        &mut self,
        lower_ptr: &[usize],
        lower_idx: &[usize],
        take: &[usize],
        fwd: Vec<usize>,
        inv: Vec<usize>,
    ) -> f64 {
        let n = fwd.len();
        // C = P A Pᵀ, upper: entry (old_i, old_j) of the lower triangle goes to row
        // min(inv[old_i], inv[old_j]) of column max(…), old columns in order (faer's layout).
        // Column k's count at c_ptr[k + 1], turned into column k's start there; the scatter moves
        // it on to column k's end, which leaves c_ptr the column pointers (no cursor copy).
        let mut c_ptr = vec![0usize; n + 1];
        for old_j in 0..n {
            let nj = inv[old_j];
            for &old_i in &lower_idx[lower_ptr[old_j]..lower_ptr[old_j + 1]] {
                c_ptr[inv[old_i].max(nj) + 1] += 1;
            }
        }
        let mut start = 0;
        for c in &mut c_ptr[1..] {
            start += std::mem::replace(c, start);
        }
        // Every place is written below; `n` (no row) until then: a fill that is not a byte
        // pattern is a plain vector loop, where a zeroed (or all-ones) one goes through
        // calloc's or memset's `rep stosb`, one instruction per byte under callgrind.
        let mut c_entries = vec![(n, 0usize); lower_idx.len()];
        for old_j in 0..n {
            let nj = inv[old_j];
            let range = lower_ptr[old_j]..lower_ptr[old_j + 1];
            for (&old_i, &at) in lower_idx[range.clone()].iter().zip(&take[range]) {
                let ni = inv[old_i];
                let (col, row) = if ni <= nj { (nj, ni) } else { (ni, nj) };
                let next = &mut c_ptr[col + 1];
                c_entries[*next] = (row, at);
                *next += 1;
            }
        }
        // One walk up the elimination tree per entry C_ik, i < k, as faer's column counts and
        // ereach both do: the nodes met before one already marked for k are a path of reach(k)
        // (a node without parent yet is a root of the forest so far, and gets k as its parent).
        // ereach stacks the paths from the end of its buffer, each path in the order walked, so
        // that reach(k) lists them last path first; each node met adds one to its L column count.
        // `n`: no parent (yet), no mark (no node is numbered n); one allocation for the three.
        let mut tree = vec![n; 3 * n];
        let (parent, rest) = tree.split_at_mut(n);
        let (mark, stack) = rest.split_at_mut(n);
        let mut count = vec![1usize; n];
        let mut reach_ptr = Vec::with_capacity(n + 1);
        let mut reach = Vec::with_capacity(2 * lower_idx.len());
        reach_ptr.push(0);
        for k in 0..n {
            mark[k] = k;
            let mut top = n;
            for &(i0, _) in &c_entries[c_ptr[k]..c_ptr[k + 1]] {
                let mut i = i0;
                let mut len = 0;
                while mark[i] != k {
                    stack[len] = i;
                    len += 1;
                    mark[i] = k;
                    count[i] += 1;
                    i = match parent[i] {
                        p if p == n => {
                            parent[i] = k;
                            k
                        }
                        p => p,
                    };
                }
                // The path to just below the paths stacked so far (a move to higher positions,
                // copied from its end: the two ranges may overlap).
                for t in (0..len).rev() {
                    stack[top - len + t] = stack[t];
                }
                top -= len;
            }
            reach.extend(stack[top..].iter().map(|&j| (j, 0)));
            reach_ptr.push(reach.len());
        }
        // L's columns: the diagonal first, then row k of each column j in reach(k), k ascending.
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0);
        let (mut n_div, mut n_mult) = (0u128, 0u128);
        // `count` becomes each column's start: the cursor of its rows below.
        let mut start = 0;
        for c in &mut count {
            n_div += *c as u128;
            n_mult += (*c as u128 * (*c as u128 + 1)) / 2;
            start += std::mem::replace(c, start);
            col_ptr.push(start);
        }
        let l_nnz = col_ptr[n];
        // Every place is written below (`n` until then, as `c_entries`).
        let mut row_idx = vec![n; l_nnz];
        let next = &mut count;
        for k in 0..n {
            row_idx[col_ptr[k]] = k;
            for e in &mut reach[reach_ptr[k]..reach_ptr[k + 1]] {
                let j = e.0;
                next[j] += 1;
                row_idx[next[j]] = k;
                e.1 = next[j];
            }
        }
        *self = Simplicial {
            c_ptr,
            c_entries,
            reach_ptr,
            reach,
            col_ptr,
            row_idx,
            fwd,
            inv,
            // Written by each solve before it is read (NaN: not a byte pattern, as `c_entries`).
            work: vec![f64::NAN; n],
            work_many: Vec::new(),
            x: vec![0.0; n],
        };
        (n_div as f64 + n_mult as f64) / l_nnz as f64
    }

    /// The numeric factorization of `values` (the caller's, in its pattern's order) into `l`
    /// (`nnz(L)` long), faer's simplicial LDLᵀ operation for operation (see the module
    /// documentation). A zero or non-finite pivot `D_k` fails with faer's index, `k + 1`. No
    /// allocation. When every `D_k` is finite so is every `L_kj`: a non-finite `L_kj = x_j/D_j`
    /// (with `x_j ≠ 0`) makes `L_kj · x_j`, and with it `D_k`, non-finite.
    fn factor(&mut self, values: &[f64], l: &mut [f64]) -> Result<(), SingularPivot> {
        let Simplicial {
            c_ptr,
            c_entries,
            reach_ptr,
            reach,
            col_ptr,
            row_idx,
            x,
            ..
        } = self;
        for k in 0..x.len() {
            for &(i, at) in &c_entries[c_ptr[k]..c_ptr[k + 1]] {
                x[i] += values[at];
            }
            let mut d = x[k];
            x[k] = 0.0;
            for &(j, pos) in &reach[reach_ptr[k]..reach_ptr[k + 1]] {
                let j_start = col_ptr[j];
                let xj = x[j];
                x[j] = 0.0;
                let lkj = xj * l[j_start].recip();
                // The rows i < k of column j: those stored before L_kj.
                for (&i, &lij) in row_idx[j_start + 1..pos].iter().zip(&l[j_start + 1..pos]) {
                    x[i] -= lij * xj;
                }
                d -= lkj * xj;
                l[pos] = lkj;
            }
            // `x` is zero again: row k touched x_k and the rows i < k of the columns j in
            // reach(k), which are ancestors of j below k, on the path from j to k, so in reach(k)
            // and reset there. So a failed pivot leaves it ready for the next factorization.
            if d == 0.0 || !d.is_finite() {
                return Err(SingularPivot { index: k + 1 });
            }
            l[col_ptr[k]] = d;
        }
        Ok(())
    }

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
            ..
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

    /// [`Self::solve`] of the `B ≤ BLOCK` columns of `b` (column-major, `n` rows each) at once,
    /// each column's operations in [`Self::solve`]'s order (so each column's result is the one
    /// column solve's, bit for bit, as faer's blocked solve's is).
    fn solve_block<const B: usize>(&mut self, values: &[f64], b: &mut [f64]) {
        let Simplicial {
            col_ptr,
            row_idx,
            fwd,
            inv,
            work_many,
            ..
        } = self;
        let n = fwd.len();
        if work_many.len() < B * n {
            work_many.resize(BLOCK * n, 0.0);
        }
        let w = &mut work_many[..B * n];
        for (row, &f) in w.chunks_exact_mut(B).zip(fwd.iter()) {
            for (c, x) in row.iter_mut().enumerate() {
                *x = b[c * n + f];
            }
        }
        for j in 0..n {
            let (start, end) = (col_ptr[j], col_ptr[j + 1]);
            let mut xj = [0.0; B];
            xj.copy_from_slice(&w[j * B..j * B + B]);
            for (&i, &l) in row_idx[start + 1..end].iter().zip(&values[start + 1..end]) {
                for (x, &y) in w[i * B..i * B + B].iter_mut().zip(&xj) {
                    *x -= l * y;
                }
            }
        }
        for j in (0..n).rev() {
            let (start, end) = (col_ptr[j], col_ptr[j + 1]);
            let mut acc = [0.0; B];
            for (&i, &l) in row_idx[start + 1..end].iter().zip(&values[start + 1..end]).rev() {
                for (a, &y) in acc.iter_mut().zip(&w[i * B..i * B + B]) {
                    *a += l * y;
                }
            }
            let d = values[start].recip();
            for (x, &a) in w[j * B..j * B + B].iter_mut().zip(&acc) {
                *x = *x * d - a;
            }
        }
        for (i, &v) in inv.iter().enumerate() {
            for (c, &x) in w[v * B..v * B + B].iter().enumerate() {
                b[c * n + i] = x;
            }
        }
    }
}

impl std::fmt::Debug for SparseLdlt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let nnz_lower = match &self.supernodal {
            Some(s) => s.take.len(),
            None => self.simplicial.c_entries.len(),
        };
        f.debug_struct("SparseLdlt")
            .field("n", &self.n)
            .field("nnz_lower", &nnz_lower)
            .field("nnz_factor", &self.l_values.len())
            .field("supernodal", &self.supernodal.is_some())
            .field("factored", &self.factored)
            .finish()
    }
}

impl Supernodal {
    /// faer's symbolic analysis of the lower triangle (`col_ptr`, `row_idx`; `take`: each
    /// entry's position in the caller's values) ordered by `fwd`/`inv`.
    fn analyze(
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        take: Vec<usize>,
        fwd: &[usize],
        inv: &[usize],
    ) -> Result<Supernodal, SingularPivot> {
        let n = fwd.len();
        let lower_pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            lower_pattern.as_ref(),
            Side::Lower,
            SymmetricOrdering::Custom(PermRef::new_checked(fwd, inv, n)),
            Default::default(),
        )
        .map_err(|_| SingularPivot { index: 0 })?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        Ok(Supernodal {
            lower: vec![0.0; take.len()],
            lower_pattern,
            take,
            symbolic,
            mem: MemBuffer::new(req),
            mem_many: None,
        })
    }

    /// faer's numeric factorization of `values` into `l_values`.
    fn factor(&mut self, values: &[f64], l_values: &mut [f64]) -> Result<(), SingularPivot> {
        for (x, &k) in self.lower.iter_mut().zip(&self.take) {
            *x = values[k];
        }
        let a = SparseColMatRef::new(self.lower_pattern.as_ref(), &self.lower);
        self.symbolic
            .factorize_numeric_ldlt(
                l_values,
                a,
                Side::Lower,
                LdltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.mem),
                Default::default(),
            )
            .map_err(|e| match e {
                LdltError::ZeroPivot { index } => SingularPivot { index },
            })?;
        if l_values.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(SingularPivot { index: 0 })
        }
    }

    /// faer's solve of the `k` columns of `b` (column-major).
    fn solve(&mut self, l_values: &[f64], b: &mut [f64], k: usize) {
        let mem = if k == 1 {
            &mut self.mem
        } else {
            if self.mem_many.as_ref().is_none_or(|(_, cols)| *cols < k) {
                let req = self.symbolic.solve_in_place_scratch::<f64>(k, Par::Seq);
                self.mem_many = Some((MemBuffer::new(req), k));
            }
            match self.mem_many.as_mut() {
                Some((mem, _)) => mem,
                None => return,
            }
        };
        let ldlt = LdltRef::new(&self.symbolic, l_values);
        let n = b.len() / k;
        let rhs = MatMut::from_column_major_slice_mut(&mut b[..n * k], n, k);
        ldlt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
    }
}

impl LinearSolver for SparseLdlt {
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot> {
        let n = pattern.n;
        self.n = n;
        self.factored = false;
        self.supernodal = None;
        self.simplicial = Simplicial::default();
        self.l_values = Vec::new();
        let (col_ptr, row_idx, take) = lower_triangle(pattern);
        // AMD on the lower triangle, which is sorted: `amd::order` orders the pattern of
        // `A + Aᵀ` as given, without `amd::order_maybe_unsorted`'s sorting copy (the ordering
        // faer's `SymmetricOrdering::Amd` computes through it, of the upper triangle).
        // AMD writes every entry (`n` until then: not a byte pattern, unlike a zeroed vector).
        let mut fwd = vec![n; n];
        let mut inv = vec![n; n];
        {
            let lower = faer::sparse::SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
            let mut amd_mem = MemBuffer::new(amd::order_scratch::<usize>(n, row_idx.len()));
            amd::order(
                &mut fwd,
                &mut inv,
                lower,
                amd::Control::default(),
                MemStack::new(&mut amd_mem),
            )
            .map_err(|_| SingularPivot { index: 0 })?;
        }
        let flops_per_entry = self.simplicial.analyze(&col_ptr, &row_idx, &take, fwd, inv);
        if flops_per_entry > SUPERNODAL_FLOPS_PER_ENTRY {
            let s = std::mem::take(&mut self.simplicial);
            let supernodal = Supernodal::analyze(col_ptr, row_idx, take, &s.fwd, &s.inv)?;
            self.l_values = vec![0.0; supernodal.symbolic.len_val()];
            self.supernodal = Some(Box::new(supernodal));
        } else {
            // Not factored yet (each factorization writes every entry before it reads it).
            self.l_values = vec![f64::NAN; self.simplicial.row_idx.len()];
        }
        Ok(())
    }

    fn factor(&mut self, _pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot> {
        self.factored = false;
        match self.supernodal.as_mut() {
            Some(s) => s.factor(values, &mut self.l_values)?,
            // Not analyzed: no structure.
            None if self.simplicial.col_ptr.len() != self.n + 1 => return Err(SingularPivot { index: 0 }),
            None => self.simplicial.factor(values, &mut self.l_values)?,
        }
        self.factored = true;
        Ok(())
    }

    fn solve_in_place(&mut self, b: &mut [f64]) {
        self.solve_many_in_place(b, 1);
    }

    fn solve_transpose_in_place(&mut self, b: &mut [f64]) {
        // The matrix is symmetric.
        self.solve_in_place(b);
    }

    fn solve_many_in_place(&mut self, b: &mut [f64], k: usize) {
        if k == 0 {
            return;
        }
        if !self.factored || b.len() < k * self.n {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        }
        match self.supernodal.as_mut() {
            Some(s) => s.solve(&self.l_values, b, k),
            None if k == 1 => self.simplicial.solve(&self.l_values, b),
            // Blocks of up to four columns, as faer's simplicial solve takes them; each column's
            // operations are in the one-column order either way, so the result is the same to
            // the bit.
            None => {
                for cols in b[..k * self.n].chunks_mut(BLOCK * self.n.max(1)) {
                    let l = &self.l_values;
                    match cols.len() / self.n.max(1) {
                        4 => self.simplicial.solve_block::<4>(l, cols),
                        3 => self.simplicial.solve_block::<3>(l, cols),
                        2 => self.simplicial.solve_block::<2>(l, cols),
                        _ => self.simplicial.solve(l, cols),
                    }
                }
            }
        }
    }

    fn solve_transpose_many_in_place(&mut self, b: &mut [f64], k: usize) {
        // The matrix is symmetric.
        self.solve_many_in_place(b, k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::SplitMix64;
    use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;

    /// A weighted 2-D mesh of `side × side` nodes with random chords (symmetric positive
    /// definite, fill under AMD), or a dense symmetric positive definite matrix of order `dense`:
    /// its full pattern (every column's rows ascending) and values.
    fn matrix(rng: &mut SplitMix64, side: usize, dense: usize) -> (CscPattern, Vec<f64>) {
        let n = if dense > 0 { dense } else { side * side };
        // Row-major.
        let mut a = vec![0.0f64; n * n];
        if dense > 0 {
            for i in 0..n {
                a[i * n + i] = n as f64;
                for j in 0..i {
                    let x = rng.uniform(-1.0, 1.0);
                    a[i * n + j] = x;
                    a[j * n + i] = x;
                }
            }
        } else {
            let mesh = crate::linalg::test_mesh(side, rng);
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = mesh[(i, j)];
                }
            }
        }
        let mut p = CscPattern {
            n,
            col_ptr: vec![0],
            row_idx: Vec::new(),
        };
        let mut v = Vec::new();
        for c in 0..n {
            for r in 0..n {
                if r == c || a[r * n + c] != 0.0 {
                    p.row_idx.push(r);
                    v.push(a[r * n + c]);
                }
            }
            p.col_ptr.push(p.row_idx.len());
        }
        (p, v)
    }

    /// The factor and a solve by faer's own sparse LDLᵀ, as this module used it before it had
    /// its own simplicial factorization: faer's symbolic analysis of the lower triangle in the
    /// same AMD order, faer's numeric factorization and solve.
    fn faers(p: &CscPattern, v: &[f64], b: &[f64]) -> (bool, Vec<usize>, Vec<usize>, Vec<f64>, Vec<f64>) {
        let n = p.n;
        let (col_ptr, row_idx, take) = lower_triangle(p);
        let lower = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let (mut fwd, mut inv) = (vec![0usize; n], vec![0usize; n]);
        let mut amd_mem = MemBuffer::new(amd::order_scratch::<usize>(n, take.len()));
        amd::order(
            &mut fwd,
            &mut inv,
            lower.as_ref(),
            amd::Control::default(),
            MemStack::new(&mut amd_mem),
        )
        .unwrap();
        let symbolic = factorize_symbolic_cholesky(
            lower.as_ref(),
            Side::Lower,
            SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, n)),
            Default::default(),
        )
        .unwrap();
        let values: Vec<f64> = take.iter().map(|&k| v[k]).collect();
        let mut l = vec![0.0; symbolic.len_val()];
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mut mem = MemBuffer::new(req);
        symbolic
            .factorize_numeric_ldlt(
                &mut l,
                SparseColMatRef::new(lower.as_ref(), &values),
                Side::Lower,
                LdltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .unwrap();
        let mut x = b.to_vec();
        LdltRef::new(&symbolic, &l).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, n, 1),
            Par::Seq,
            MemStack::new(&mut mem),
        );
        let (simplicial, cp, ri) = match symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => (true, s.col_ptr().to_vec(), s.row_idx().to_vec()),
            SymbolicCholeskyRaw::Supernodal(_) => (false, Vec::new(), Vec::new()),
        };
        (simplicial, cp, ri, l, x)
    }

    /// The module's simplicial factorization is faer's to the bit: the same structure (faer's
    /// symbolic factor's column pointers and row indices), the same values and the same solve;
    /// a factor faer makes supernodal is left to faer (and agrees with it). Meshes with fill
    /// and dense matrices on both sides of faer's supernodal threshold.
    #[test]
    fn the_simplicial_factor_is_faers_to_the_bit() {
        let mut rng = SplitMix64::new(23);
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let mut counts = Vec::new();
        for (side, dense) in [
            (1, 0),
            (2, 0),
            (5, 0),
            (12, 0),
            (25, 0),
            (0, 5),
            (0, 60),
            (0, 130),
        ] {
            let (p, v) = matrix(&mut rng, side, dense);
            let b: Vec<f64> = (0..p.n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let (simplicial, cp, ri, l, x) = faers(&p, &v, &b);
            let mut s = SparseLdlt::default();
            s.analyze(&p).unwrap();
            s.factor(&p, &v).unwrap();
            assert_eq!(s.supernodal.is_none(), simplicial, "n = {}", p.n);
            if simplicial {
                assert_eq!(s.simplicial.col_ptr, cp, "n = {}", p.n);
                assert_eq!(s.simplicial.row_idx, ri, "n = {}", p.n);
            }
            assert_eq!(bits(&s.l_values), bits(&l), "n = {}", p.n);
            let mut got = b.clone();
            s.solve_in_place(&mut got);
            assert_eq!(bits(&got), bits(&x), "n = {}", p.n);
            // Factored again (the accumulator left zero), and several columns at once.
            s.factor(&p, &v).unwrap();
            assert_eq!(bits(&s.l_values), bits(&l), "n = {}", p.n);
            // (faer's supernodal solve of two columns rounds differently from its one-column
            // solve; the simplicial one does not.)
            if simplicial {
                // 1 to 9 different columns (blocks of 4, 3, 2 and 1), each as its one-column
                // solve (faer's, above).
                for k in 1..=9 {
                    let rhs: Vec<f64> = (0..k * p.n).map(|_| rng.uniform(-1.0, 1.0)).collect();
                    let mut many = rhs.clone();
                    s.solve_many_in_place(&mut many, k);
                    for (col, got) in rhs.chunks_exact(p.n.max(1)).zip(many.chunks_exact(p.n.max(1))) {
                        let mut one = col.to_vec();
                        s.solve_in_place(&mut one);
                        assert_eq!(bits(got), bits(&one), "n = {}, {k} columns", p.n);
                    }
                }
            }
            counts.push((p.n, simplicial));
        }
        // Both kinds were met.
        assert!(
            counts.iter().any(|c| c.1) && counts.iter().any(|c| !c.1),
            "{counts:?}"
        );
    }

    /// A bad pivot fails with faer's index (`k + 1`) and leaves the factorization usable: the
    /// same pattern with good values factors to faer's bits afterwards.
    #[test]
    fn a_bad_pivot_fails_and_the_next_factorization_is_clean() {
        let mut rng = SplitMix64::new(4);
        let (p, v) = matrix(&mut rng, 6, 0);
        let mut s = SparseLdlt::default();
        s.analyze(&p).unwrap();
        assert_eq!(s.factor(&p, &vec![0.0; v.len()]), Err(SingularPivot { index: 1 }));
        // The pivot eliminated last not a number: every row before it is factored first.
        let last = s.simplicial.fwd[p.n - 1];
        let mut bad = v.clone();
        let at = (p.col_ptr[last]..p.col_ptr[last + 1])
            .find(|&k| p.row_idx[k] == last)
            .unwrap();
        bad[at] = f64::NAN;
        assert_eq!(s.factor(&p, &bad), Err(SingularPivot { index: p.n }));
        let mut x = vec![1.0; p.n];
        s.solve_in_place(&mut x);
        assert!(x.iter().all(|x| x.is_nan()));
        let b: Vec<f64> = (0..p.n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let (_, _, _, l, expect) = faers(&p, &v, &b);
        s.factor(&p, &v).unwrap();
        assert_eq!(s.l_values, l);
        let mut got = b.clone();
        s.solve_in_place(&mut got);
        assert_eq!(got, expect);
    }
}
