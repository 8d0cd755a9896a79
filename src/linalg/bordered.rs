//! A symmetric matrix with a small unsymmetric border: LDLᵀ of the symmetric block and a dense LU
//! of the Schur complement.
//!
//! The matrix is split at `s = n − r` into
//!
//! ```text
//!     ┌ A  B ┐      A (s × s) symmetric, B (s × r), C (r × s), D (r × r),
//! M = │      │
//!     └ C  D ┘      S = D − C·A⁻¹·B   (the Schur complement of A, r × r, dense)
//! ```
//!
//! and factored as `A = L·D·Lᵀ` (sparse LDLᵀ, [`SparseLdlt`]), `W = A⁻¹·B` (r solves in
//! one blocked pass, kept), and `S = P·L·U` ([`DenseLu`]). Then
//!
//! ```text
//! M·x = b:   y = A⁻¹·b_A,   z = S⁻¹·(b_C − C·y),   x = (y − W·z, z)
//! Mᵀ·x = b:  w = S⁻ᵀ·(b_C − Wᵀ·b_A),   x = (A⁻¹·(b_A − Cᵀ·w), w)     (A = Aᵀ)
//! ```
//!
//! The power flow uses it for the row-scaled Jacobian of a grid with ratio unknowns (PFCs and
//! DC/DC converters): the balance rows and voltage columns are the symmetric block, the few
//! control rows and ratio columns the border. The cost is one LDLᵀ, `r` solves and `r³/3` per
//! factorization and one solve plus `O(s·r)` per solve: cheaper than a general sparse LU while
//! `r` is small against the factor's size (the solver chooses, [`BorderedLdlt::worthwhile`]).

use super::{CscPattern, DenseLu, LinearSolver, SingularPivot, SparseLdlt};

/// The largest number of entries of `W = A⁻¹·B` (`s · r`) the bordered factorization holds:
/// 2²² values, 32 MiB.
pub const BORDER_MAX_ENTRIES: usize = 1 << 22;

/// LDLᵀ of the leading symmetric block and a dense LU of the Schur complement of a matrix whose
/// last `r` rows and columns are a border (see the [module documentation](self)). Only the lower
/// triangle of the leading block is read; the caller guarantees that the block is symmetric.
#[derive(Debug, Default)]
pub struct BorderedLdlt {
    /// Order of the border, `r`.
    border: usize,
    /// Order of the leading block, `s`.
    s: usize,
    a_pattern: CscPattern,
    /// Position in the full values of each entry of `a_pattern`.
    a_take: Vec<usize>,
    a_values: Vec<f64>,
    ldlt: SparseLdlt,
    /// `(row, column − s, position)` of each entry of B.
    b_entries: Vec<(usize, usize, usize)>,
    /// `(row − s, column, position)` of each entry of C.
    c_entries: Vec<(usize, usize, usize)>,
    /// The values of C, as last factored, in the order of `c_entries`.
    c_values: Vec<f64>,
    /// `(row − s, column − s, position)` of each entry of D.
    d_entries: Vec<(usize, usize, usize)>,
    /// `W = A⁻¹·B`, column-major s × r.
    w: Vec<f64>,
    /// The Schur complement, column-major r × r, and its LU.
    schur: Vec<f64>,
    schur_pattern: CscPattern,
    schur_lu: DenseLu,
    factored: bool,
}

impl BorderedLdlt {
    /// A bordered factorization whose last `border` rows and columns are the border.
    pub fn new(border: usize) -> Self {
        BorderedLdlt {
            border,
            ..Default::default()
        }
    }

    /// The order of the border.
    pub fn border(&self) -> usize {
        self.border
    }

    /// Whether a border of `border` rows on a matrix of order `n` is worth factoring this way
    /// rather than by a general sparse LU: a border of at most 16 (measured on generated grids,
    /// where 4 ratio unknowns at 200 buses and up to 16 at 1,000 buses made the bordered solve
    /// the faster, and 20 at 1,000 the slower), and `W` within [`BORDER_MAX_ENTRIES`].
    pub fn worthwhile(n: usize, border: usize) -> bool {
        border > 0 && border <= 8 && border < n && (n - border).saturating_mul(border) <= BORDER_MAX_ENTRIES
    }
}

/// The order `s = n − r` of the leading block of a matrix of order `n` with a border of `r`; an
/// error (index 0) for an empty border or one that leaves no leading block.
pub(super) fn leading_order(n: usize, r: usize) -> Result<usize, SingularPivot> {
    if r == 0 || r >= n {
        return Err(SingularPivot { index: 0 });
    }
    Ok(n - r)
}

impl LinearSolver for BorderedLdlt {
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot> {
        let n = pattern.n;
        let r = self.border;
        let s = leading_order(n, r)?;
        self.s = s;
        self.factored = false;
        self.b_entries.clear();
        self.c_entries.clear();
        self.d_entries.clear();
        self.a_take.clear();
        let mut col_ptr = Vec::with_capacity(s + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for c in 0..n {
            for k in pattern.col_ptr[c]..pattern.col_ptr[c + 1] {
                let row = pattern.row_idx[k];
                match (row < s, c < s) {
                    (true, true) => {
                        row_idx.push(row);
                        self.a_take.push(k);
                    }
                    (true, false) => self.b_entries.push((row, c - s, k)),
                    (false, true) => self.c_entries.push((row - s, c, k)),
                    (false, false) => self.d_entries.push((row - s, c - s, k)),
                }
            }
            if c < s {
                col_ptr.push(row_idx.len());
            }
        }
        self.a_pattern = CscPattern {
            n: s,
            col_ptr,
            row_idx,
        };
        self.a_values = vec![0.0; self.a_take.len()];
        self.ldlt.analyze(&self.a_pattern)?;
        self.w = vec![0.0; s * r];
        self.schur = vec![0.0; r * r];
        self.schur_pattern = CscPattern {
            n: r,
            col_ptr: (0..=r).map(|c| c * r).collect(),
            row_idx: (0..r * r).map(|k| k % r).collect(),
        };
        self.schur_lu.analyze(&self.schur_pattern)
    }

    fn factor(&mut self, _pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot> {
        self.factored = false;
        let (s, r) = (self.s, self.border);
        for (x, &k) in self.a_values.iter_mut().zip(&self.a_take) {
            *x = values[k];
        }
        self.ldlt.factor(&self.a_pattern, &self.a_values)?;
        // W = A⁻¹·B.
        self.w.iter_mut().for_each(|x| *x = 0.0);
        for &(row, col, k) in &self.b_entries {
            self.w[col * s + row] += values[k];
        }
        self.ldlt.solve_many_in_place(&mut self.w, r);
        // S = D − C·W.
        self.schur.iter_mut().for_each(|x| *x = 0.0);
        for &(row, col, k) in &self.d_entries {
            self.schur[col * r + row] += values[k];
        }
        self.c_values.clear();
        self.c_values
            .extend(self.c_entries.iter().map(|&(_, _, k)| values[k]));
        for (&(row, col, _), &c) in self.c_entries.iter().zip(&self.c_values) {
            for j in 0..r {
                self.schur[j * r + row] -= c * self.w[j * s + col];
            }
        }
        if self.schur.iter().any(|x| !x.is_finite()) {
            return Err(SingularPivot { index: s });
        }
        self.schur_lu
            .factor(&self.schur_pattern, &self.schur)
            .map_err(|p| SingularPivot { index: s + p.index })?;
        self.factored = true;
        Ok(())
    }

    fn solve_in_place(&mut self, b: &mut [f64]) {
        if !self.factored || b.len() != self.s + self.border {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        }
        let s = self.s;
        let (b_a, b_c) = b.split_at_mut(s);
        // y = A⁻¹·b_A; z = S⁻¹·(b_C − C·y); x_A = y − W·z.
        self.ldlt.solve_in_place(b_a);
        for (&(row, col, _), &c) in self.c_entries.iter().zip(&self.c_values) {
            b_c[row] -= c * b_a[col];
        }
        self.schur_lu.solve_in_place(b_c);
        for (j, &z) in b_c.iter().enumerate() {
            if z != 0.0 {
                for (x, &w) in b_a.iter_mut().zip(&self.w[j * s..(j + 1) * s]) {
                    *x -= w * z;
                }
            }
        }
    }

    fn solve_transpose_in_place(&mut self, b: &mut [f64]) {
        if !self.factored || b.len() != self.s + self.border {
            b.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        }
        let s = self.s;
        let (b_a, b_c) = b.split_at_mut(s);
        // w = S⁻ᵀ·(b_C − Wᵀ·b_A); x_A = A⁻¹·(b_A − Cᵀ·w).
        for (j, x) in b_c.iter_mut().enumerate() {
            let dot: f64 = self.w[j * s..(j + 1) * s]
                .iter()
                .zip(b_a.iter())
                .map(|(w, y)| w * y)
                .sum();
            *x -= dot;
        }
        self.schur_lu.solve_transpose_in_place(b_c);
        for (&(row, col, _), &c) in self.c_entries.iter().zip(&self.c_values) {
            b_a[col] -= c * b_c[row];
        }
        self.ldlt.solve_in_place(b_a);
    }
}
