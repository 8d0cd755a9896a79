//! A symmetric matrix with a diagonal border whose every column is proportional to its row: the
//! border eliminated locally, and LDLᵀ of what is left.
//!
//! The matrix is split at `s = n − r` as in [`super::bordered`],
//!
//! ```text
//!     ┌ A  B ┐      A (s × s) symmetric, B (s × r), C (r × s),
//! M = │      │      D = diag(d_1 … d_r)  (each border row has only its own border column),
//!     └ C  D ┘      K = A − B·D⁻¹·C      (the Schur complement of D, s × s, sparse)
//! ```
//!
//! `K` is a sum of `A` and one rank-one term `b_e·c_eᵀ/d_e` per border index `e` (`b_e` the
//! column of B, `c_e` the row of C). When every `b_e` is a multiple of `c_e`, `b_e = λ_e·c_e`,
//! each term is symmetric and so is `K`: it is factored by LDLᵀ ([`SparseLdlt`]) on the pattern
//! of `A` with the entries `supp(c_e) × supp(c_e)` added. Then
//!
//! ```text
//! M·x = b:   K·x_A = b_A − B·D⁻¹·b_C,   x_C = D⁻¹·(b_C − C·x_A)
//! Mᵀ·x = b:  K·x_A = b_A − Cᵀ·D⁻¹·b_C,  x_C = D⁻¹·(b_C − Bᵀ·x_A)     (Kᵀ = K)
//! ```
//!
//! The cost is that of the LDLᵀ of `A` plus `O(Σ |supp(c_e)|²)`: a border of any order costs
//! about nothing, where [`super::BorderedLdlt`] pays one solve per border column.
//!
//! **Where it applies in the power flow.** A PFC in power mode whose output bus is a junction
//! carrying only the controlled line, measured there (the way PFCs sit in series with a line, and
//! the way the generator places them), has its ratio column in the balance rows of its group
//! (`g`) and of the line's far bus (`y`) only, and its control row in their voltage columns only:
//! the power of the line at the junction, `P = −V_j·I_j`, enters the group's balance as `−P`, and
//! the far bus through `V_y·g·(V_y − V_j)`. With the junction voltage `V_j = V_x·(1 + n)`, both
//! depend on `(V_x, n)` only through `V_j`, so in the row-scaled Jacobian
//!
//! ```text
//! b_e = (∂F_g/∂n / V_x, ∂F_y/∂n / V_y) = −(1/(1+n)) · (∂P/∂V_x, ∂P/∂V_y) = −c_e/(1 + n),
//! ```
//!
//! which is the proportionality above (eqs. 20–22 with the PFC's lossless balance, eq. 17): the
//! eliminated system is the network with the controlled line replaced by a fixed power at its
//! junction and a voltage-dependent one at its far end. The factorization checks the
//! proportionality numerically (to [`PROPORTIONAL_TOLERANCE`] of the column's size) and reports
//! the border index as singular when it does not hold (a PFC in current mode, a junction with a
//! second line), so that the solver falls back to a general LU.

use super::{CscPattern, LinearSolver, SingularPivot, SparseLdlt};

/// The largest relative difference `max|b_e − λ_e·c_e| / max|b_e|` accepted as proportional. The
/// two vectors are computed by different formulas, each to a few units of round-off; a border that
/// is not proportional differs by order one.
pub const PROPORTIONAL_TOLERANCE: f64 = 1e-9;

/// The border eliminated through its diagonal, and LDLᵀ of the symmetric Schur complement (see the
/// [module documentation](self)). Only the lower triangle of the leading block is read; the
/// caller guarantees that the block is symmetric.
#[derive(Debug, Default)]
pub struct EliminatedLdlt {
    /// Order of the border, `r`.
    border: usize,
    /// Order of the leading block, `s`.
    s: usize,
    /// The lower triangle of K.
    k_pattern: CscPattern,
    k_values: Vec<f64>,
    /// `(position in the full values, position in k_values)` of each lower entry of A.
    a_take: Vec<(usize, usize)>,
    /// `support[support_ptr[e]..support_ptr[e + 1]]`: the rows of `b_e` and columns of `c_e`
    /// (ascending, indices below `s`).
    support_ptr: Vec<usize>,
    support: Vec<usize>,
    /// Position in the full values of `b_e` and `c_e` at each support index (`usize::MAX`: none).
    b_pos: Vec<usize>,
    c_pos: Vec<usize>,
    /// Position in the full values of `d_e`.
    d_pos: Vec<usize>,
    /// Entries of the analyzed pattern.
    nnz: usize,
    /// `fill[fill_ptr[e]..fill_ptr[e + 1]]`: `(i, k, position in k_values)` of the lower
    /// entries of `supp(c_e) × supp(c_e)`, `i` and `k` offsets into the support.
    fill_ptr: Vec<usize>,
    fill: Vec<(usize, usize, usize)>,
    /// `b_e`, `c_e` (aligned with `support`) and `d_e` as last factored.
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    ldlt: SparseLdlt,
    /// Scratch of multi-column solves: the leading parts of the columns, packed.
    packed: Vec<f64>,
    factored: bool,
}

impl EliminatedLdlt {
    /// An eliminated factorization whose last `border` rows and columns are the border.
    pub fn new(border: usize) -> Self {
        EliminatedLdlt {
            border,
            ..Default::default()
        }
    }

    /// The order of the border.
    pub fn border(&self) -> usize {
        self.border
    }

    /// `x_A −= Σ_e u_e · (x_C[e] / d_e)`, with `u` = B (`use_b`) or Cᵀ.
    fn subtract_border(&self, x_a: &mut [f64], x_c: &[f64], use_b: bool) {
        let u = if use_b { &self.b } else { &self.c };
        for (e, (&xc, &d)) in x_c.iter().zip(&self.d).enumerate() {
            let t = xc / d;
            if t != 0.0 {
                let span = self.support_ptr[e]..self.support_ptr[e + 1];
                for (&i, &w) in self.support[span.clone()].iter().zip(&u[span]) {
                    x_a[i] -= w * t;
                }
            }
        }
    }

    /// `x_C[e] = (x_C[e] − u_e · x_A) / d_e`, with `u` = C (`use_c`) or Bᵀ.
    fn border_part(&self, x_a: &[f64], x_c: &mut [f64], use_c: bool) {
        let u = if use_c { &self.c } else { &self.b };
        for (e, (xc, &d)) in x_c.iter_mut().zip(&self.d).enumerate() {
            let span = self.support_ptr[e]..self.support_ptr[e + 1];
            let dot: f64 = self.support[span.clone()]
                .iter()
                .zip(&u[span])
                .map(|(&i, &w)| w * x_a[i])
                .sum();
            *xc = (*xc - dot) / d;
        }
    }

    fn solve_impl(&mut self, b: &mut [f64], k: usize, transpose: bool) {
        let n = self.s + self.border;
        if !self.factored || k == 0 || b.len() != k * n {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        }
        let s = self.s;
        for col in b.chunks_exact_mut(n) {
            let (x_a, x_c) = col.split_at_mut(s);
            self.subtract_border(x_a, x_c, !transpose);
        }
        if k == 1 {
            self.ldlt.solve_in_place(&mut b[..s]);
        } else {
            // The leading parts of the columns, packed for one blocked pass through the factor.
            let mut packed = std::mem::take(&mut self.packed);
            packed.clear();
            packed.extend(b.chunks_exact(n).flat_map(|c| c[..s].iter().copied()));
            self.ldlt.solve_many_in_place(&mut packed, k);
            for (col, p) in b.chunks_exact_mut(n).zip(packed.chunks_exact(s)) {
                col[..s].copy_from_slice(p);
            }
            self.packed = packed;
        }
        for col in b.chunks_exact_mut(n) {
            let (x_a, x_c) = col.split_at_mut(s);
            self.border_part(x_a, x_c, !transpose);
        }
    }
}

impl LinearSolver for EliminatedLdlt {
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot> {
        let n = pattern.n;
        let r = self.border;
        self.factored = false;
        // Until the analysis succeeds, `factor` refuses.
        self.d_pos.clear();
        self.nnz = 0;
        let s = super::bordered::leading_order(n, r)?;
        self.s = s;
        let mut a_pairs = Vec::new();
        let mut a_pos = Vec::new();
        // (e, index, position) of the entries of B and of C.
        let mut b_entries = Vec::new();
        let mut c_entries = Vec::new();
        let mut d_pos = vec![usize::MAX; r];
        for c in 0..n {
            for k in pattern.col_ptr[c]..pattern.col_ptr[c + 1] {
                let row = pattern.row_idx[k];
                match (row < s, c < s) {
                    (true, true) => {
                        if row >= c {
                            a_pairs.push((row, c));
                            a_pos.push(k);
                        }
                    }
                    (true, false) => b_entries.push((c - s, row, k)),
                    (false, true) => c_entries.push((row - s, c, k)),
                    (false, false) if row == c => d_pos[c - s] = k,
                    // A border row with another border column: D is not diagonal.
                    (false, false) => return Err(SingularPivot { index: c }),
                }
            }
        }
        if let Some(e) = d_pos.iter().position(|&k| k == usize::MAX) {
            return Err(SingularPivot { index: s + e });
        }
        // The supports, border index by border index (a stable sort keeps each one's entries in
        // index order for B, column order for C).
        b_entries.sort_by_key(|&(e, i, _)| (e, i));
        c_entries.sort_by_key(|&(e, i, _)| (e, i));
        self.support_ptr.clear();
        self.support.clear();
        self.b_pos.clear();
        self.c_pos.clear();
        self.support_ptr.push(0);
        let (mut bi, mut ci) = (0, 0);
        for e in 0..r {
            // Merge the two sorted lists of e's indices.
            loop {
                let nb = b_entries.get(bi).filter(|x| x.0 == e);
                let nc = c_entries.get(ci).filter(|x| x.0 == e);
                let (i, bp, cp) = match (nb, nc) {
                    (None, None) => break,
                    (Some(&(_, i, p)), None) => {
                        bi += 1;
                        (i, p, usize::MAX)
                    }
                    (None, Some(&(_, i, p))) => {
                        ci += 1;
                        (i, usize::MAX, p)
                    }
                    (Some(&(_, ib, pb)), Some(&(_, ic, pc))) => match ib.cmp(&ic) {
                        std::cmp::Ordering::Less => {
                            bi += 1;
                            (ib, pb, usize::MAX)
                        }
                        std::cmp::Ordering::Greater => {
                            ci += 1;
                            (ic, usize::MAX, pc)
                        }
                        std::cmp::Ordering::Equal => {
                            bi += 1;
                            ci += 1;
                            (ib, pb, pc)
                        }
                    },
                };
                self.support.push(i);
                self.b_pos.push(bp);
                self.c_pos.push(cp);
            }
            self.support_ptr.push(self.support.len());
        }
        // K's lower pattern: A's, and supp(c_e) × supp(c_e).
        let mut pairs = a_pairs;
        let n_a = pairs.len();
        let mut fill_local = Vec::new();
        self.fill_ptr.clear();
        self.fill_ptr.push(0);
        for e in 0..r {
            let sup = &self.support[self.support_ptr[e]..self.support_ptr[e + 1]];
            for (ia, &i) in sup.iter().enumerate() {
                for (ik, &k) in sup[..=ia].iter().enumerate() {
                    pairs.push((i, k));
                    fill_local.push((ia, ik));
                }
            }
            self.fill_ptr.push(fill_local.len());
        }
        let (k_pattern, slot) = CscPattern::from_pairs(s, &pairs);
        self.a_take = a_pos.into_iter().zip(slot[..n_a].iter().copied()).collect();
        self.fill = fill_local
            .into_iter()
            .zip(&slot[n_a..])
            .map(|((ia, ik), &p)| (ia, ik, p))
            .collect();
        self.k_values = vec![0.0; k_pattern.nnz()];
        self.k_pattern = k_pattern;
        self.d_pos = d_pos;
        self.nnz = pattern.nnz();
        self.b = vec![0.0; self.support.len()];
        self.c = vec![0.0; self.support.len()];
        self.d = vec![0.0; r];
        self.ldlt.analyze(&self.k_pattern)
    }

    fn factor(&mut self, _pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot> {
        self.factored = false;
        let s = self.s;
        // Not analyzed (or analyzed for a larger pattern): nothing to factor.
        if s == 0 || self.d_pos.len() != self.border || values.len() < self.nnz {
            return Err(SingularPivot { index: 0 });
        }
        self.k_values.iter_mut().for_each(|x| *x = 0.0);
        for &(from, to) in &self.a_take {
            self.k_values[to] += values[from];
        }
        let at = |p: usize| if p == usize::MAX { 0.0 } else { values[p] };
        for (x, &p) in self.b.iter_mut().zip(&self.b_pos) {
            *x = at(p);
        }
        for (x, &p) in self.c.iter_mut().zip(&self.c_pos) {
            *x = at(p);
        }
        for e in 0..self.border {
            let d = values[self.d_pos[e]];
            let span = self.support_ptr[e]..self.support_ptr[e + 1];
            let (b, c) = (&self.b[span.clone()], &self.c[span]);
            // b_e = λ·c_e, λ from c's largest entry.
            let (b_max, c_max, t_max) = b.iter().zip(c).enumerate().fold(
                (0.0f64, 0.0f64, 0usize),
                |(bm, cm, tm), (t, (&bv, &cv))| {
                    let bm = bm.max(bv.abs());
                    if cv.abs() > cm {
                        (bm, cv.abs(), t)
                    } else {
                        (bm, cm, tm)
                    }
                },
            );
            // (max ignores NaN: a non-finite entry is refused on its own.)
            let finite = b.iter().chain(c).all(|x| x.is_finite());
            let proportional = b_max == 0.0
                || (c_max > 0.0 && {
                    let lambda = b[t_max] / c[t_max];
                    b.iter()
                        .zip(c)
                        .all(|(&bv, &cv)| (bv - lambda * cv).abs() <= PROPORTIONAL_TOLERANCE * b_max)
                });
            if !(finite && d.is_finite() && d != 0.0 && proportional) {
                return Err(SingularPivot { index: s + e });
            }
            self.d[e] = d;
            // K −= (b·cᵀ)/d on the lower triangle, symmetrised.
            for &(i, k, p) in &self.fill[self.fill_ptr[e]..self.fill_ptr[e + 1]] {
                self.k_values[p] -= 0.5 * (b[i] * c[k] + b[k] * c[i]) / d;
            }
        }
        self.ldlt.factor(&self.k_pattern, &self.k_values)?;
        self.factored = true;
        Ok(())
    }

    fn solve_in_place(&mut self, b: &mut [f64]) {
        self.solve_impl(b, 1, false);
    }

    fn solve_transpose_in_place(&mut self, b: &mut [f64]) {
        self.solve_impl(b, 1, true);
    }

    fn solve_many_in_place(&mut self, b: &mut [f64], k: usize) {
        self.solve_impl(b, k, false);
    }

    fn solve_transpose_many_in_place(&mut self, b: &mut [f64], k: usize) {
        self.solve_impl(b, k, true);
    }
}
