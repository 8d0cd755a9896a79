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
    /// position in the value array. Every index must be below `n`. O(pairs + n), done once per
    /// layout: the pairs taken in row order (a stable counting sort by row first, skipped when
    /// they already come row by row, as [`crate::equations::System`] enumerates them), each
    /// column's rows then arrive ascending, so that one pass counts the distinct rows of every
    /// column and a second places them, a duplicate landing on the slot of the row before it.
    pub fn from_pairs(n: usize, pairs: &[(usize, usize)]) -> (CscPattern, Vec<usize>) {
        if pairs.windows(2).all(|w| w[0].0 <= w[1].0) {
            return Self::from_pairs_in_row_order(n, pairs, 0..pairs.len());
        }
        let mut start = vec![0usize; n + 1];
        for &(r, _) in pairs {
            start[r + 1] += 1;
        }
        for k in 0..n {
            start[k + 1] += start[k];
        }
        // Every place of `by_row` and `slot` is written (`pairs.len()` until then).
        let mut by_row = vec![pairs.len(); pairs.len()];
        for (k, &(r, _)) in pairs.iter().enumerate() {
            by_row[start[r]] = k;
            start[r] += 1;
        }
        let (pattern, in_order) = Self::from_pairs_in_row_order(n, pairs, by_row.iter().copied());
        let mut slot = vec![pairs.len(); pairs.len()];
        for (&k, &s) in by_row.iter().zip(&in_order) {
            slot[k] = s;
        }
        (pattern, slot)
    }

    /// [`Self::from_pairs`] with `order`, the pair indices in row order (taken twice); the slots
    /// come in that order.
    fn from_pairs_in_row_order(
        n: usize,
        pairs: &[(usize, usize)],
        order: impl Iterator<Item = usize> + Clone,
    ) -> (CscPattern, Vec<usize>) {
        // The last row seen in each column (`n`: none yet; every row is below n). Fills that are
        // not byte patterns (`n` here, in `row_idx` and in `from_pairs`' scratch) are plain
        // vector loops, where zeros or `usize::MAX` go through memset's `rep stosb`, one
        // instruction per byte under callgrind.
        let mut last = vec![n; n];
        let mut col_ptr = vec![0usize; n + 1];
        for k in order.clone() {
            let (r, c) = pairs[k];
            if last[c] != r {
                last[c] = r;
                col_ptr[c + 1] += 1;
            }
        }
        // Column c's count at col_ptr[c + 1], turned into its start there; placing the rows
        // moves it on to the column's end, which leaves col_ptr the column pointers.
        let mut start = 0;
        for p in &mut col_ptr[1..] {
            start += std::mem::replace(p, start);
        }
        last.fill(n);
        // Every place is written below (`n` until then).
        let mut row_idx = vec![n; start];
        // Pushed, not zeroed and then written.
        let mut slot = Vec::with_capacity(pairs.len());
        for k in order {
            let (r, c) = pairs[k];
            let next = &mut col_ptr[c + 1];
            if last[c] != r {
                last[c] = r;
                row_idx[*next] = r;
                *next += 1;
            }
            slot.push(*next - 1);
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
        for (n, row_order) in [1usize, 2, 7, 40]
            .into_iter()
            .flat_map(|n| [(n, false), (n, true)])
        {
            let mut pairs: Vec<(usize, usize)> = (0..5 * n)
                .map(|_| {
                    let r = (rng.uniform(0.0, n as f64) as usize).min(n - 1);
                    let c = (rng.uniform(0.0, n as f64) as usize).min(n - 1);
                    (r, c)
                })
                .collect();
            if row_order {
                // The pairs row by row (columns in any order), as the system enumerates them.
                pairs.sort_by_key(|&(r, _)| r);
            }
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
