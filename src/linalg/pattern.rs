//! The sparsity pattern of the Newton Jacobian, in compressed sparse columns.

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
