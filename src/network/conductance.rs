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

    /// `I_i = Σ_j G_ij V_j` in branch form, `Σ_{j≠i} g_ij (V_i − V_j) + g_s,i V_i`, for every bus.
    ///
    /// The two forms are equal in exact arithmetic; the branch form does not cancel
    /// `G_ii V_i` against `Σ G_ij V_j`, so that a line of tiny resistance (huge `g`) carries its
    /// current to the precision the voltage difference allows. Also returns, per bus,
    /// `Σ_{j≠i} g_ij (|V_i| + |V_j|)`, the size of the terms, for the round-off floor.
    pub fn current_into(&self, v: &[f64], current: &mut [f64], scale: &mut [f64]) {
        let n = self.n().min(v.len()).min(current.len()).min(scale.len());
        for i in 0..n {
            let (start, d, end) = (self.row_ptr[i], self.diag[i], self.row_ptr[i + 1]);
            let vi = v[i];
            let (mut acc, mut size) = (self.shunt[i] * vi, 0.0);
            let mut branch = |k: usize| {
                let (gij, vj) = (self.val[k], v[self.col[k]]);
                acc -= gij * (vi - vj);
                size -= gij * (vi.abs() + vj.abs());
            };
            // The entries left of the diagonal, then right of it: column order, the diagonal
            // skipped.
            (start..d).for_each(&mut branch);
            (d + 1..end).for_each(&mut branch);
            current[i] = acc;
            scale[i] = size;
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

/// Builds the conductance matrix of eq. 6 from the line list in O(N + lines · log degree); see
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
    let mut entries: Vec<(usize, f64)> = vec![(0, 0.0); total];
    let mut fill: Vec<usize> = row_ptr[..n_bus].to_vec();
    let mut shunt = vec![0.0; n_bus];
    for (i, slot) in fill.iter_mut().enumerate() {
        entries[*slot] = (i, 0.0);
        *slot += 1;
    }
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
    // Sort each row by column and merge parallel lines.
    let mut col = Vec::with_capacity(total);
    let mut val = Vec::with_capacity(total);
    let mut diag = Vec::with_capacity(n_bus);
    let mut new_ptr = Vec::with_capacity(n_bus + 1);
    new_ptr.push(0);
    for i in 0..n_bus {
        let row = &mut entries[row_ptr[i]..row_ptr[i + 1]];
        row.sort_unstable_by_key(|e| e.0);
        for &(j, x) in row.iter() {
            if col.len() > *new_ptr.last().unwrap_or(&0) && col.last() == Some(&j) {
                if let Some(last) = val.last_mut() {
                    *last += x;
                }
            } else {
                if j == i {
                    diag.push(col.len());
                }
                col.push(j);
                val.push(x);
            }
        }
        new_ptr.push(col.len());
    }
    Conductance {
        row_ptr: new_ptr,
        col,
        val,
        diag,
        shunt,
    }
}
