//! The conductance matrix G of eqs. 5–6, stored sparse (compressed rows, both triangles), with
//! the branch-form current that the residual and the post-processing evaluate.

use std::ops::Index;

use nalgebra::DMatrix;

use crate::network::PuLine;

/// The conductance matrix G of eq. 6 in compressed sparse row form, both triangles stored, with a
/// diagonal entry in every row (zero for a bus without lines):
///
/// ```text
/// G_ii = Σ_j (g_ij + g_si)     (driving-point conductance, with the shunt halves at bus i)
/// G_ij = −g_ij                 (transfer conductance, i ≠ j; parallel lines add up)
/// ```
///
/// so that `I = G · V` (eq. 5). Storage is O(N + lines). Beside the entries it keeps the shunt
/// conductance at each bus, `g_s,i = Σ_j G_ij`, as summed from the line shunts, so that the
/// current can be evaluated in branch form (see [`Conductance::current_into`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Conductance {
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    diag: Vec<usize>,
    shunt: Vec<f64>,
}

impl Conductance {
    /// Order N.
    pub fn n(&self) -> usize {
        self.diag.len()
    }

    /// Stored entries (diagonal included).
    pub fn nnz(&self) -> usize {
        self.val.len()
    }

    /// Row `i`: its column indices (ascending) and values.
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        (&self.col[r.clone()], &self.val[r])
    }

    /// [`Self::row`] and [`Self::diag_position`] at once.
    pub fn row_and_diagonal(&self, i: usize) -> (&[usize], &[f64], usize) {
        let (start, end) = (self.row_ptr[i], self.row_ptr[i + 1]);
        (&self.col[start..end], &self.val[start..end], self.diag[i] - start)
    }

    /// Position of the diagonal entry of row `i` in the value array of [`Self::row`]'s storage.
    pub fn diag_position(&self, i: usize) -> usize {
        self.diag[i] - self.row_ptr[i]
    }

    /// The shunt conductance at bus `i`, `Σ_j G_ij` (pu).
    pub fn shunt(&self, i: usize) -> f64 {
        self.shunt[i]
    }

    /// The range of row `i`'s entries in [`Self::columns`] and [`Self::values`].
    pub(crate) fn row_range(&self, i: usize) -> std::ops::Range<usize> {
        self.row_ptr[i]..self.row_ptr[i + 1]
    }

    /// The column of every stored entry, row after row.
    pub(crate) fn columns(&self) -> &[usize] {
        &self.col
    }

    /// The value of every stored entry, row after row.
    pub(crate) fn values(&self) -> &[f64] {
        &self.val
    }

    /// `Σ_{j≠i} g_ij = G_ii − g_s,i` of every bus (the series conductances of its lines), by bus,
    /// to rounding.
    pub(crate) fn line_conductance_sums(&self) -> impl Iterator<Item = f64> + '_ {
        self.diag
            .iter()
            .zip(&self.shunt)
            .map(|(&d, &g_s)| self.val[d] - g_s)
    }

    /// The shunt conductance at every bus ([`Self::shunt`]), by bus.
    pub(crate) fn shunts(&self) -> &[f64] {
        &self.shunt
    }

    /// `I_i = Σ_j G_ij V_j` in branch form, `Σ_{j≠i} g_ij (V_i − V_j) + g_s,i V_i`, for every bus.
    ///
    /// The two forms are equal in exact arithmetic; the branch form does not cancel
    /// `G_ii V_i` against `Σ G_ij V_j`, so that a line of tiny resistance (huge `g`) carries its
    /// current to the precision the voltage difference allows. [`Self::sizes_into`] gives the
    /// size of its terms.
    pub fn current_into(&self, v: &[f64], current: &mut [f64]) {
        let rows = self.row_ptr.windows(2).zip(&self.shunt);
        for ((ends, &g_s), (cur, &vi)) in rows.zip(current.iter_mut().zip(v)) {
            let (Some(cols), Some(vals)) = (self.col.get(ends[0]..ends[1]), self.val.get(ends[0]..ends[1]))
            else {
                continue;
            };
            // Column order. The diagonal's term is g_ii·(V_i − V_i) = 0 exactly for a finite
            // V_i, so it is not skipped (no branch per entry; the sum is the same to the bit).
            let mut acc = g_s * vi;
            for (&j, &gij) in cols.iter().zip(vals) {
                acc -= gij * (vi - v[j]);
            }
            *cur = acc;
        }
    }

    /// Per bus, `Σ_{j≠i} g_ij (|V_i| + |V_j|)`: the size of the terms of
    /// [`Self::current_into`]'s sums, for the round-off floor (computed only where the floor can
    /// decide convergence or name an ill-conditioned row).
    pub fn sizes_into(&self, v: &[f64], size: &mut [f64]) {
        let rows = self.row_ptr.windows(2).zip(&self.diag);
        for ((ends, &d), (size_out, &vi)) in rows.zip(size.iter_mut().zip(v)) {
            let (start, end) = (ends[0], ends[1]);
            let (Some(cols), Some(vals)) = (self.col.get(start..end), self.val.get(start..end)) else {
                continue;
            };
            let diag = d.wrapping_sub(start);
            let mut total = 0.0;
            for (k, (&j, &gij)) in cols.iter().zip(vals).enumerate() {
                if k != diag {
                    total -= gij * (vi.abs() + v[j].abs());
                }
            }
            *size_out = total;
        }
    }

    /// The dense matrix (for tests and inspection; O(N²) memory).
    pub fn to_dense(&self) -> DMatrix<f64> {
        let n = self.n();
        let mut d = DMatrix::zeros(n, n);
        for i in 0..n {
            let (cols, vals) = self.row(i);
            for (&j, &x) in cols.iter().zip(vals) {
                d[(i, j)] = x;
            }
        }
        d
    }
}

impl Index<(usize, usize)> for Conductance {
    type Output = f64;

    /// `G[(i, j)]`, zero where no line joins `i` and `j` (binary search in row `i`).
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        let (cols, vals) = self.row(i);
        match cols.binary_search(&j) {
            Ok(k) => &vals[k],
            Err(_) => &0.0,
        }
    }
}

/// Builds the conductance matrix of eq. 6 from the line list in O(N + lines); see
/// [`Conductance`]. Line ends must be below `n_bus`.
pub fn conductance_matrix(n_bus: usize, lines: &[PuLine]) -> Conductance {
    // Count the entries of each row: the diagonal plus one per line end.
    let mut count = vec![1usize; n_bus];
    for l in lines {
        count[l.from.0] += 1;
        count[l.to.0] += 1;
    }
    let mut row_ptr = Vec::with_capacity(n_bus + 1);
    row_ptr.push(0);
    for c in &count {
        row_ptr.push(row_ptr.last().copied().unwrap_or(0) + c);
    }
    let total = row_ptr[n_bus];
    // Row after row, pushed (not zeroed and then written): the diagonal, then one place per line
    // end, filled below in line order (`fill`: the next free place of each row).
    let mut entries: Vec<(usize, f64)> = Vec::with_capacity(total);
    for (i, &c) in count.iter().enumerate() {
        entries.extend(std::iter::repeat_n((i, 0.0), c));
    }
    let mut fill: Vec<usize> = row_ptr[..n_bus].iter().map(|&p| p + 1).collect();
    let mut shunt = vec![0.0; n_bus];
    for l in lines {
        let (f, t) = (l.from.0, l.to.0);
        let half = 0.5 * l.g_shunt_pu;
        entries[row_ptr[f]].1 += l.g_series_pu + half;
        entries[row_ptr[t]].1 += l.g_series_pu + half;
        shunt[f] += half;
        shunt[t] += half;
        entries[fill[f]] = (t, -l.g_series_pu);
        fill[f] += 1;
        entries[fill[t]] = (f, -l.g_series_pu);
        fill[t] += 1;
    }
    // Each row sorted by column, parallel lines merged, by one transposition: source rows j
    // ascending, each row's diagonal when its own turn comes and its line ends to the rows they
    // name, so that every row receives its columns ascending and a column's parallel lines in
    // line order (as `merge_row`, which `Conductance::refresh_rows` sums rows with, merges them).
    // `count` becomes each row's cursor, from its start; every place is written up to the
    // cursor (`n_bus` and NaN until then: fills that are not byte patterns, which a zeroed
    // allocation's `rep stosb` would clear at one instruction per byte under callgrind).
    for (c, &p) in count.iter_mut().zip(&row_ptr) {
        *c = p;
    }
    let mut col = vec![n_bus; total];
    let mut val = vec![f64::NAN; total];
    let mut diag = Vec::with_capacity(n_bus);
    let mut merged = false;
    for j in 0..n_bus {
        let row = &entries[row_ptr[j]..row_ptr[j + 1]];
        let d = count[j];
        col[d] = j;
        val[d] = row[0].1;
        count[j] = d + 1;
        diag.push(d);
        for &(t, x) in &row[1..] {
            let c = count[t];
            if c > row_ptr[t] && col[c - 1] == j {
                val[c - 1] += x;
                merged = true;
            } else {
                col[c] = j;
                val[c] = x;
                count[t] = c + 1;
            }
        }
    }
    // Parallel lines left places unused at the ends of their rows: close the gaps.
    let row_ptr = if merged {
        let mut new_ptr = Vec::with_capacity(n_bus + 1);
        new_ptr.push(0);
        let mut w = 0;
        for t in 0..n_bus {
            let start = row_ptr[t];
            diag[t] = diag[t] - start + w;
            for r in start..count[t] {
                col[w] = col[r];
                val[w] = val[r];
                w += 1;
            }
            new_ptr.push(w);
        }
        col.truncate(w);
        val.truncate(w);
        new_ptr
    } else {
        row_ptr
    };
    Conductance {
        row_ptr,
        col,
        val,
        diag,
        shunt,
    }
}

/// Sorts row `i`'s entries (diagonal first, then one per line end in line order, as
/// [`conductance_matrix`] lays them out) by column, merges parallel lines (a column's in line
/// order: the sort is stable) and appends the row to `col`/`val`; returns the position of the
/// diagonal entry. [`Conductance::refresh_rows`] sums its rows here, in the order
/// [`conductance_matrix`]'s transposition sums them, so that it gives the same values bit for bit.
fn merge_row(i: usize, row: &mut [(usize, f64)], col: &mut Vec<usize>, val: &mut Vec<f64>) -> usize {
    let start = col.len();
    let mut diag = start;
    row.sort_by_key(|e| e.0);
    for &(j, x) in row.iter() {
        if col.len() > start && col.last() == Some(&j) {
            if let Some(last) = val.last_mut() {
                *last += x;
            }
        } else {
            if j == i {
                diag = col.len();
            }
            col.push(j);
            val.push(x);
        }
    }
    diag
}

impl Conductance {
    /// Recomputes rows `rows` (values and shunts) from `lines`, the lines this matrix was built
    /// from with conductances changed (ends unchanged), exactly as [`conductance_matrix`] sums
    /// them: the result equals `conductance_matrix(n, lines)` bit for bit, so that a line taken
    /// out (zero conductances) and put back gives the matrix of a network built with it out, and
    /// then the original. The pattern stays (a line of zero conductance keeps its entries).
    /// O(lines) per row. Returns false, changing nothing, when `lines` does not fit the pattern
    /// (a row out of range, or an end moved).
    pub fn refresh_rows(&mut self, rows: &[usize], lines: &[PuLine]) -> bool {
        if rows.iter().any(|&i| i >= self.n()) {
            return false;
        }
        // One pass over the lines for all rows: those at one of them, in line order.
        let at: Vec<&PuLine> = lines
            .iter()
            .filter(|l| rows.contains(&l.from.0) || rows.contains(&l.to.0))
            .collect();
        let mut entries: Vec<(usize, f64)> = Vec::new();
        let (mut col, mut val) = (Vec::new(), Vec::new());
        let mut updates = Vec::with_capacity(rows.len());
        for &i in rows {
            // Row i as conductance_matrix lays it out: the diagonal, then each line end in order.
            let (mut d, mut shunt) = (0.0, 0.0);
            entries.clear();
            entries.push((i, 0.0));
            for l in &at {
                for (a, b) in [(l.from.0, l.to.0), (l.to.0, l.from.0)] {
                    if a == i {
                        let half = 0.5 * l.g_shunt_pu;
                        d += l.g_series_pu + half;
                        shunt += half;
                        entries.push((b, -l.g_series_pu));
                    }
                }
            }
            entries[0].1 = d;
            col.clear();
            val.clear();
            let diag = merge_row(i, &mut entries, &mut col, &mut val);
            let r = self.row_ptr[i]..self.row_ptr[i + 1];
            if self.col[r.clone()] != col[..] || self.diag[i] - r.start != diag {
                return false;
            }
            updates.push((i, val.clone(), shunt));
        }
        for (i, v, shunt) in updates {
            let start = self.row_ptr[i];
            self.val[start..start + v.len()].copy_from_slice(&v);
            self.shunt[i] = shunt;
        }
        true
    }
}
