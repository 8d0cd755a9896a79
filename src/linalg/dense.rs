//! Dense LU with partial pivoting, for small systems.
//!
//! The matrix is stored column-major (`(r, c)` at `c·n + r`), so that every inner loop runs down
//! a column. Up to [`SMALL_MAX`] unknowns the factorization and the solves run in a copy of the
//! code for that exact order (a const-generic kernel: fixed loop bounds, no bounds checks, no
//! allocation); above, one loop for any order. Both do the same operations in the same order, so
//! their results are identical to the bit.
//!
//! The Jacobian can be written straight into the dense storage ([`DenseLu::zeroed_matrix`], then
//! [`DenseLu::factor_filled`]), without the compressed values and their scatter.

use super::{CscPattern, LinearSolver, SingularPivot};

/// Largest order factored by a kernel specialised for its size.
pub const SMALL_MAX: usize = 12;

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

/// A pivot this small relative to its own column's original entries is numerical noise: the
/// column depends on the others. (Relative to the column, not the whole matrix, so that a weakly
/// connected bus with tiny conductances is not mistaken for a singular one.)
fn noise(n: usize) -> f64 {
    f64::EPSILON * (n.max(1) as f64) * 16.0
}

impl DenseLu {
    /// An LU for dense `n × n` matrices, ready for [`Self::zeroed_matrix`] and
    /// [`Self::factor_filled`] (what [`LinearSolver::analyze`] of any `n × n` pattern gives).
    pub fn of_order(n: usize) -> DenseLu {
        DenseLu {
            n,
            a: vec![0.0; n * n],
            swaps: vec![0; n],
            tiny: vec![0.0; n],
        }
    }

    /// The order analyzed for.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The n × n column-major storage, zeroed, for the caller to write the matrix into (entry
    /// `(r, c)` at `c·n + r`) before [`Self::factor_filled`]. Empty before [`LinearSolver::analyze`].
    pub fn zeroed_matrix(&mut self) -> &mut [f64] {
        self.a.fill(0.0);
        &mut self.a
    }

    /// Factors the matrix written into [`Self::zeroed_matrix`], in place. The same result as
    /// [`LinearSolver::factor`] given the matrix's entries.
    pub fn factor_filled(&mut self) -> Result<(), SingularPivot> {
        macro_rules! small {
            ($($k:literal)*) => {
                match self.n {
                    $($k => factor_small::<$k>(&mut self.a, &mut self.swaps),)*
                    _ => self.factor_any(),
                }
            };
        }
        small!(1 2 3 4 5 6 7 8 9 10 11 12)
    }

    /// [`Self::factor_filled`] for any order.
    fn factor_any(&mut self) -> Result<(), SingularPivot> {
        let n = self.n;
        let noise = noise(n);
        for (t, col) in self.tiny.iter_mut().zip(self.a.chunks_exact(n.max(1))) {
            *t = noise * col.iter().fold(0.0_f64, |big, x| big.max(x.abs()));
        }
        self.eliminate()
    }

    /// As [`Self::factor_filled`], a pivot of column `k` being noise when it is below
    /// `noise · scale[k]` instead of relative to the column's entries: for a matrix whose entries
    /// are sums that cancel, `scale[k]` the largest sum of magnitudes in column `k`.
    pub fn factor_filled_with_scale(&mut self, scale: &[f64]) -> Result<(), SingularPivot> {
        let noise = noise(self.n);
        for (k, t) in self.tiny.iter_mut().enumerate() {
            *t = noise * scale.get(k).copied().unwrap_or(f64::INFINITY);
        }
        self.eliminate()
    }

    /// Gaussian elimination with partial pivoting in place, against the thresholds in `tiny`.
    fn eliminate(&mut self) -> Result<(), SingularPivot> {
        let n = self.n;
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

    /// [`LinearSolver::solve_in_place`] for any order.
    fn solve_any(&self, b: &mut [f64]) {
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

/// Column `c` of an `N × N` column-major matrix as an array (`None` only if `a` is too short,
/// which [`DenseLu`] never lets happen).
fn column<const N: usize>(a: &[f64], c: usize) -> Option<&[f64; N]> {
    a.get(c * N..c * N + N)?.try_into().ok()
}

/// The factorization of [`DenseLu::factor_any`] for order `N`, in a stack copy of the matrix: the
/// same operations in the same order.
#[allow(clippy::needless_range_loop)] // Index loops over fixed bounds: no bounds checks.
fn factor_small<const N: usize>(a: &mut [f64], swaps: &mut [usize]) -> Result<(), SingularPivot> {
    let mut m = [[0.0_f64; N]; N];
    for (c, col) in m.iter_mut().enumerate() {
        if let Some(src) = column::<N>(a, c) {
            *col = *src;
        }
    }
    let noise = noise(N);
    let mut tiny = [0.0_f64; N];
    for (t, col) in tiny.iter_mut().zip(&m) {
        // The largest |entry| of the column, in two interleaved halves: `max` is exact and
        // ignores NaN, so any order gives the same value as one pass.
        let (mut even, mut odd) = (0.0_f64, 0.0_f64);
        let mut pairs = col.chunks_exact(2);
        for pair in &mut pairs {
            even = even.max(pair[0].abs());
            odd = odd.max(pair[1].abs());
        }
        for x in pairs.remainder() {
            even = even.max(x.abs());
        }
        *t = noise * even.max(odd);
    }
    for k in 0..N {
        let (mut p, mut best) = (k, m[k][k].abs());
        for r in k + 1..N {
            let v = m[k][r].abs();
            if v > best {
                best = v;
                p = r;
            }
        }
        if best <= tiny[k] || best.is_nan() {
            return Err(SingularPivot { index: k });
        }
        if let Some(s) = swaps.get_mut(k) {
            *s = p;
        }
        if p != k {
            for col in m.iter_mut() {
                col.swap(p, k);
            }
        }
        let inv = 1.0 / m[k][k];
        // The multipliers, as a whole column with zeros at rows 0..=k: the update below then
        // runs over the whole column (a fixed length the compiler unrolls and vectorises), and
        // rows 0..=k get `x − 0·u = x`. (To the bit: those rows hold U, whose entries are never
        // −0 — the matrix is a sum onto +0 and a difference is −0 only of −0 — and the update of
        // a +0 or non-zero x by ±0 leaves it as it was.)
        let mut l = [0.0_f64; N];
        for r in k + 1..N {
            let x = m[k][r] * inv;
            m[k][r] = x;
            l[r] = x;
        }
        for c in k + 1..N {
            let u = m[c][k];
            if u != 0.0 {
                for r in 0..N {
                    m[c][r] -= l[r] * u;
                }
            }
        }
    }
    for (dst, col) in a.chunks_exact_mut(N).zip(&m) {
        dst.copy_from_slice(col);
    }
    Ok(())
}

/// [`DenseLu::solve_any`] for order `N`.
fn solve_small<const N: usize>(a: &[f64], swaps: &[usize], b: &mut [f64]) {
    let Some(b) = b.get_mut(..N) else { return };
    let mut y = [0.0_f64; N];
    y.copy_from_slice(b);
    for (k, &p) in swaps.iter().enumerate().take(N) {
        if p < N {
            y.swap(k, p);
        }
    }
    for k in 0..N {
        let yk = y[k];
        if yk != 0.0 {
            if let Some(l) = column::<N>(a, k) {
                for (x, &lr) in y[k + 1..].iter_mut().zip(&l[k + 1..]) {
                    *x -= lr * yk;
                }
            }
        }
    }
    for k in (0..N).rev() {
        let Some(u) = column::<N>(a, k) else { return };
        y[k] /= u[k];
        let yk = y[k];
        if yk != 0.0 {
            for (x, &ur) in y[..k].iter_mut().zip(&u[..k]) {
                *x -= ur * yk;
            }
        }
    }
    b.copy_from_slice(&y);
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
        let a = self.zeroed_matrix();
        for c in 0..n {
            let range = pattern.col_ptr[c]..pattern.col_ptr[c + 1];
            for (&r, &x) in pattern.row_idx[range.clone()].iter().zip(&values[range]) {
                // Added onto +0, as the Jacobian is filled: no entry is −0 (see factor_small).
                a[c * n + r] += x;
            }
        }
        self.factor_filled()
    }

    fn solve_in_place(&mut self, b: &mut [f64]) {
        macro_rules! small {
            ($($k:literal)*) => {
                match self.n {
                    $($k => solve_small::<$k>(&self.a, &self.swaps, b),)*
                    _ => self.solve_any(b),
                }
            };
        }
        small!(1 2 3 4 5 6 7 8 9 10 11 12)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::SplitMix64;

    /// A dense `n × n` pattern.
    fn full(n: usize) -> CscPattern {
        let pairs: Vec<(usize, usize)> = (0..n).flat_map(|c| (0..n).map(move |r| (r, c))).collect();
        CscPattern::from_pairs(n, &pairs).0
    }

    /// The kernels for each small order do what the loop for any order does, to the bit:
    /// factors, row exchanges, solutions, and the column a singular matrix is reported at.
    #[test]
    fn small_kernels_equal_the_general_loop() {
        let mut rng = SplitMix64::new(17);
        for n in 1..=SMALL_MAX {
            for trial in 0..4 {
                let mut a: Vec<f64> = (0..n * n)
                    .map(|_| {
                        let x = rng.uniform(-1.0, 1.0);
                        // Sparse-looking, like a Jacobian: zeros that the updates skip.
                        if x.abs() < 0.3 {
                            0.0
                        } else {
                            x
                        }
                    })
                    .collect();
                for k in 0..n {
                    a[k * n + k] += 0.5;
                }
                if trial == 3 && n > 1 {
                    // Column n−1 a copy of column 0: singular.
                    let first: Vec<f64> = a[..n].to_vec();
                    a[(n - 1) * n..].copy_from_slice(&first);
                }
                let (mut small, mut any) = (DenseLu::default(), DenseLu::default());
                for lu in [&mut small, &mut any] {
                    lu.analyze(&full(n)).unwrap();
                    lu.zeroed_matrix().copy_from_slice(&a);
                }
                let (rs, ra) = (small.factor_filled(), any.factor_any());
                assert_eq!(rs, ra, "n = {n}, trial {trial}");
                if rs.is_err() {
                    continue;
                }
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&small.a), bits(&any.a), "n = {n}");
                assert_eq!(small.swaps, any.swaps, "n = {n}");
                let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let (mut xs, mut xa) = (b.clone(), b.clone());
                small.solve_in_place(&mut xs);
                any.solve_any(&mut xa);
                assert_eq!(bits(&xs), bits(&xa), "n = {n}");
                // And it is a solution.
                for r in 0..n {
                    let ax: f64 = (0..n).map(|c| a[c * n + r] * xs[c]).sum();
                    assert!((ax - b[r]).abs() < 1e-9, "n = {n}: residual {}", ax - b[r]);
                }
            }
        }
    }
}
