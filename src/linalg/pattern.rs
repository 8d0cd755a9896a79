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
    /// position in the value array. Every index must be below `n`. O(pairs + n): a stable
    /// counting sort by row, then by column (a radix sort on `(column, row)`), done once per
    /// layout.
    pub fn from_pairs(n: usize, pairs: &[(usize, usize)]) -> (CscPattern, Vec<usize>) {
        let mut start = vec![0usize; n + 1];
        let mut by_row = vec![0usize; pairs.len()];
        for &(r, _) in pairs {
            start[r + 1] += 1;
        }
        for k in 0..n {
            start[k + 1] += start[k];
        }
        for (k, &(r, _)) in pairs.iter().enumerate() {
            by_row[start[r]] = k;
            start[r] += 1;
        }
        start.iter_mut().for_each(|x| *x = 0);
        for &(_, c) in pairs {
            start[c + 1] += 1;
        }
        for k in 0..n {
            start[k + 1] += start[k];
        }
        let mut order = vec![0usize; pairs.len()];
        for &k in &by_row {
            let c = pairs[k].1;
            order[start[c]] = k;
            start[c] += 1;
        }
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

#[cfg(test)]
mod tests {
    use super::CscPattern;
    use crate::generate::SplitMix64;

    #[test]
    fn from_pairs_sorts_merges_and_places_every_pair() {
        let mut rng = SplitMix64::new(3);
        for n in [1usize, 2, 7, 40] {
            let pairs: Vec<(usize, usize)> = (0..5 * n)
                .map(|_| {
                    let r = (rng.uniform(0.0, n as f64) as usize).min(n - 1);
                    let c = (rng.uniform(0.0, n as f64) as usize).min(n - 1);
                    (r, c)
                })
                .collect();
            let (p, slot) = CscPattern::from_pairs(n, &pairs);
            // The reference: the sorted set of distinct (column, row).
            let mut expect: Vec<(usize, usize)> = pairs.iter().map(|&(r, c)| (c, r)).collect();
            expect.sort_unstable();
            expect.dedup();
            let got: Vec<(usize, usize)> = (0..n)
                .flat_map(|c| {
                    p.row_idx[p.col_ptr[c]..p.col_ptr[c + 1]]
                        .iter()
                        .map(move |&r| (c, r))
                })
                .collect();
            assert_eq!(got, expect);
            for (k, &(r, c)) in pairs.iter().enumerate() {
                assert_eq!(p.row_idx[slot[k]], r);
                assert!(p.col_ptr[c] <= slot[k] && slot[k] < p.col_ptr[c + 1]);
            }
        }
    }
}
