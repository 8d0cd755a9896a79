//! The linear-solve seam of the Newton iteration: `J · Δx = b` on a fixed sparsity pattern.
//!
//! The solver assembles the Jacobian's values in the order of a [`CscPattern`] (compressed sparse
//! columns), computed once per layout, and only sees [`LinearSolver`]:
//!
//! - [`LinearSolver::analyze`] does the symbolic work once per pattern (for the sparse LU: the
//!   fill-reducing column ordering and the elimination structure);
//! - [`LinearSolver::factor`] does the numeric factorization of new values on that pattern;
//! - [`LinearSolver::solve_in_place`] solves with the last factorization, as often as wanted (a
//!   chord step reuses it).
//!
//! - [`LinearSolver::solve_transpose_in_place`] solves with its transpose (adjoint sensitivities);
//!   [`LinearSolver::solve_many_in_place`] and [`LinearSolver::solve_transpose_many_in_place`]
//!   solve several right-hand sides at once (the sparse factorizations in one blocked pass).
//!
//! Five factorizations sit behind it, one module each: [`DenseLu`] ([`dense`]), partial pivoting
//! on a dense copy, fastest for small systems; [`SparseLu`] ([`lu`]), faer's sparse LU (COLAMD
//! ordering, simplicial or supernodal by faer's own flop estimate, partial pivoting);
//! [`SparseLdlt`] ([`ldlt`]), LDLᵀ for symmetric matrices (faer's AMD ordering, then a simplicial factorization of its own that is faer's to the bit, or faer's supernodal one); [`BorderedLdlt`]
//! ([`bordered`]), the LDLᵀ of a symmetric block with a small unsymmetric border as a dense Schur
//! complement; and [`EliminatedLdlt`] ([`eliminated`]), a diagonal border whose columns are
//! proportional to its rows eliminated locally, and the LDLᵀ of the symmetric rest. The sparse costs grow with the factor's nonzeros. The pattern is [`CscPattern`]
//! ([`pattern`]). [`RowUpdate`] ([`rows`]) corrects a factorization for a matrix that differs
//! from the factored one in a few rows (Woodbury's identity).

pub mod bordered;
pub mod dense;
pub mod eliminated;
pub mod ldlt;
pub mod lu;
pub mod pattern;
pub mod rows;

pub use bordered::BorderedLdlt;
pub use dense::DenseLu;
pub use eliminated::EliminatedLdlt;
pub use ldlt::SparseLdlt;
pub use lu::SparseLu;
pub use pattern::CscPattern;
pub use rows::RowUpdate;

/// A column of the matrix had no usable pivot: the unknown at `index` is not determined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SingularPivot {
    /// Column (unknown) without a pivot.
    pub index: usize,
}

/// Solves square linear systems on a fixed pattern: analyze once, factor and solve repeatedly.
pub trait LinearSolver {
    /// Symbolic analysis of `pattern`. Must be called before [`Self::factor`] and again whenever
    /// the pattern changes.
    fn analyze(&mut self, pattern: &CscPattern) -> Result<(), SingularPivot>;
    /// Numeric factorization of `values`, given in the order of the analyzed pattern's entries.
    fn factor(&mut self, pattern: &CscPattern, values: &[f64]) -> Result<(), SingularPivot>;
    /// Overwrites `b` with the solution of `A · x = b` for the last factored `A`.
    fn solve_in_place(&mut self, b: &mut [f64]);
    /// Overwrites `b` with the solution of `Aᵀ · x = b` for the last factored `A` (adjoint solves).
    fn solve_transpose_in_place(&mut self, b: &mut [f64]);
    /// Overwrites the `k` right-hand sides in `b` (column-major, `b.len() = k · n`) with the
    /// solutions of `A · X = B`; by default one column at a time.
    fn solve_many_in_place(&mut self, b: &mut [f64], k: usize) {
        if k == 0 {
            return;
        }
        let n = b.len() / k;
        for col in b.chunks_exact_mut(n) {
            self.solve_in_place(col);
        }
    }
    /// As [`Self::solve_many_in_place`] with `Aᵀ`.
    fn solve_transpose_many_in_place(&mut self, b: &mut [f64], k: usize) {
        if k == 0 {
            return;
        }
        let n = b.len() / k;
        for col in b.chunks_exact_mut(n) {
            self.solve_transpose_in_place(col);
        }
    }
}

/// For the solvers' tests: a weighted 2-D mesh of `side × side` nodes, each tied to its right and
/// lower neighbours (conductances 0.5–2) and to one random node (0.1–1), with a shunt of 0.01 at
/// every node: a symmetric positive definite matrix, with fill under AMD.
#[cfg(test)]
pub(crate) fn test_mesh(side: usize, rng: &mut crate::generate::SplitMix64) -> nalgebra::DMatrix<f64> {
    let n = side * side;
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
    let tie = |a: &mut nalgebra::DMatrix<f64>, i: usize, j: usize, g: f64| {
        a[(i, i)] += g;
        a[(j, j)] += g;
        a[(i, j)] -= g;
        a[(j, i)] -= g;
    };
    for i in 0..n {
        if i % side + 1 < side {
            tie(&mut a, i, i + 1, rng.uniform(0.5, 2.0));
        }
        if i + side < n {
            tie(&mut a, i, i + side, rng.uniform(0.5, 2.0));
        }
        let j = rng.below(n);
        if j != i {
            tie(&mut a, i, j, rng.uniform(0.1, 1.0));
        }
        a[(i, i)] += 0.01;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::SplitMix64;
    use nalgebra::DMatrix;

    /// The pattern of the entries of a dense matrix that `keep` selects, with the values in
    /// pattern order.
    fn pattern_of(a: &DMatrix<f64>, keep: impl Fn(usize, usize) -> bool) -> (CscPattern, Vec<f64>) {
        let n = a.nrows();
        let pairs: Vec<(usize, usize)> = (0..n)
            .flat_map(|c| (0..n).map(move |r| (r, c)))
            .filter(|&(r, c)| keep(r, c))
            .collect();
        let (p, slot) = CscPattern::from_pairs(n, &pairs);
        let mut v = vec![0.0; p.nnz()];
        for (k, &(r, c)) in pairs.iter().enumerate() {
            v[slot[k]] += a[(r, c)];
        }
        (p, v)
    }

    /// The full pattern of a dense matrix, with its values in pattern order.
    fn dense_pattern(a: &DMatrix<f64>) -> (CscPattern, Vec<f64>) {
        pattern_of(a, |_, _| true)
    }

    /// The pattern of a matrix's nonzero entries and its diagonal.
    fn sparse_pattern(a: &DMatrix<f64>) -> (CscPattern, Vec<f64>) {
        pattern_of(a, |r, c| r == c || a[(r, c)] != 0.0)
    }

    /// `s` analyzed for `p` and factored with `v`.
    fn factored<S: LinearSolver>(mut s: S, p: &CscPattern, v: &[f64]) -> S {
        s.analyze(p).unwrap();
        s.factor(p, v).unwrap();
        s
    }

    fn solve_with(s: &mut dyn LinearSolver, a: &DMatrix<f64>, b: &[f64]) -> Result<Vec<f64>, SingularPivot> {
        let (p, v) = dense_pattern(a);
        s.analyze(&p)?;
        s.factor(&p, &v)?;
        let mut x = b.to_vec();
        s.solve_in_place(&mut x);
        Ok(x)
    }

    #[test]
    fn solves_a_pivoting_system() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        let x = [1.0, -2.0, 0.5];
        let b: Vec<f64> = (0..3).map(|r| (0..3).map(|c| a[(r, c)] * x[c]).sum()).collect();
        for s in [
            &mut DenseLu::default() as &mut dyn LinearSolver,
            &mut SparseLu::default(),
        ] {
            let got = solve_with(s, &a, &b).unwrap();
            for k in 0..3 {
                approx::assert_abs_diff_eq!(got[k], x[k], epsilon = 1e-14);
            }
        }
    }

    #[test]
    fn agrees_with_nalgebra_on_random_systems() {
        let mut rng = SplitMix64::new(99);
        for n in [1usize, 2, 5, 17, 40] {
            let a = DMatrix::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let expect = a
                .clone()
                .lu()
                .solve(&nalgebra::DVector::from_column_slice(&b))
                .unwrap();
            for s in [
                &mut DenseLu::default() as &mut dyn LinearSolver,
                &mut SparseLu::default(),
            ] {
                let x = solve_with(s, &a, &b).unwrap();
                let residual = (&a * nalgebra::DVector::from_column_slice(&x))
                    - nalgebra::DVector::from_column_slice(&b);
                assert!(residual.amax() < 1e-10, "n = {n}: residual {}", residual.amax());
                for k in 0..n {
                    approx::assert_relative_eq!(x[k], expect[k], max_relative = 1e-8, epsilon = 1e-10);
                }
            }
        }
    }

    #[test]
    fn ldlt_solves_a_symmetric_positive_definite_system() {
        let mut rng = SplitMix64::new(7);
        for n in [1usize, 3, 12, 30] {
            let b0 = DMatrix::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
            let a = &b0 * b0.transpose() + DMatrix::identity(n, n) * (n as f64);
            let x: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let b: Vec<f64> = (0..n).map(|r| (0..n).map(|c| a[(r, c)] * x[c]).sum()).collect();
            let got = solve_with(&mut SparseLdlt::default(), &a, &b).unwrap();
            for k in 0..n {
                approx::assert_abs_diff_eq!(got[k], x[k], epsilon = 1e-12);
            }
        }
    }

    /// The one-column LDLᵀ solve and the solve of one column through `solve_many_in_place` agree
    /// bit for bit and solve the system, on sparse symmetric positive definite matrices (a
    /// weighted 2-D mesh with random chords, AMD-ordered, fill) and on a dense one. (That the
    /// factor and the solves are faer's to the bit is tested in [`ldlt`]'s tests, against faer's
    /// own factorization.)
    #[test]
    fn the_one_column_ldlt_solve_is_the_many_column_one_to_the_bit() {
        let mut rng = SplitMix64::new(11);
        for side in [1usize, 4, 9, 15] {
            let a = test_mesh(side, &mut rng);
            let b0 = DMatrix::from_fn(5, 5, |_, _| rng.uniform(-1.0, 1.0));
            let dense = &b0 * b0.transpose() + DMatrix::identity(5, 5) * 5.0;
            for m in [a, dense] {
                let (p, v) = sparse_pattern(&m);
                let mut s = factored(SparseLdlt::default(), &p, &v);
                let b: Vec<f64> = (0..m.nrows()).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let (mut one, mut many) = (b.clone(), b.clone());
                s.solve_in_place(&mut one);
                s.solve_many_in_place(&mut many, 1);
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&one), bits(&many), "n = {}", m.nrows());
                let residual = &m * nalgebra::DVector::from_column_slice(&one)
                    - nalgebra::DVector::from_column_slice(&b);
                assert!(
                    residual.amax() < 1e-10,
                    "n = {}: residual {}",
                    m.nrows(),
                    residual.amax()
                );
            }
        }
    }

    #[test]
    fn several_right_hand_sides_at_once_agree_with_one_at_a_time() {
        let mut rng = SplitMix64::new(5);
        let n = 23;
        let b0 = DMatrix::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
        // Symmetric positive definite, so that every factorization applies.
        let a = &b0 * b0.transpose() + DMatrix::identity(n, n) * (n as f64);
        let (p, v) = dense_pattern(&a);
        let k = 5;
        let rhs: Vec<f64> = (0..n * k).map(|_| rng.uniform(-1.0, 1.0)).collect();
        for s in [
            &mut DenseLu::default() as &mut dyn LinearSolver,
            &mut SparseLu::default(),
            &mut SparseLdlt::default(),
        ] {
            s.analyze(&p).unwrap();
            s.factor(&p, &v).unwrap();
            for transpose in [false, true] {
                let mut many = rhs.clone();
                let mut one = rhs.clone();
                if transpose {
                    s.solve_transpose_many_in_place(&mut many, k);
                    one.chunks_exact_mut(n)
                        .for_each(|c| s.solve_transpose_in_place(c));
                } else {
                    s.solve_many_in_place(&mut many, k);
                    one.chunks_exact_mut(n).for_each(|c| s.solve_in_place(c));
                }
                for (x, y) in many.iter().zip(&one) {
                    approx::assert_abs_diff_eq!(x, y, epsilon = 1e-13);
                }
            }
        }
    }

    /// A random matrix whose leading `n − r` block is symmetric positive definite and whose
    /// border is not symmetric.
    fn bordered_matrix(rng: &mut SplitMix64, n: usize, r: usize) -> DMatrix<f64> {
        let s = n - r;
        let b0 = DMatrix::from_fn(s, s, |_, _| rng.uniform(-1.0, 1.0));
        let a = &b0 * b0.transpose() + DMatrix::identity(s, s) * (s as f64);
        DMatrix::from_fn(n, n, |i, j| {
            if i < s && j < s {
                a[(i, j)]
            } else {
                rng.uniform(-1.0, 1.0) + if i == j { 2.0 } else { 0.0 }
            }
        })
    }

    #[test]
    fn bordered_ldlt_agrees_with_the_dense_lu_both_ways() {
        let mut rng = SplitMix64::new(11);
        for (n, r) in [(2usize, 1usize), (5, 2), (17, 3), (40, 8)] {
            let a = bordered_matrix(&mut rng, n, r);
            let (p, v) = dense_pattern(&a);
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut dense = factored(DenseLu::default(), &p, &v);
            let mut bordered = factored(BorderedLdlt::new(r), &p, &v);
            for transpose in [false, true] {
                let (mut x, mut y) = (b.clone(), b.clone());
                if transpose {
                    dense.solve_transpose_in_place(&mut x);
                    bordered.solve_transpose_in_place(&mut y);
                } else {
                    dense.solve_in_place(&mut x);
                    bordered.solve_in_place(&mut y);
                }
                let m = if transpose { a.transpose() } else { a.clone() };
                let residual =
                    &m * nalgebra::DVector::from_column_slice(&y) - nalgebra::DVector::from_column_slice(&b);
                assert!(
                    residual.amax() < 1e-12,
                    "n = {n}, r = {r}: residual {}",
                    residual.amax()
                );
                for k in 0..n {
                    approx::assert_relative_eq!(x[k], y[k], max_relative = 1e-10, epsilon = 1e-12);
                }
            }
        }
    }

    #[test]
    fn a_singular_schur_complement_names_its_border_column() {
        // A = I (2 × 2), border of 1 whose row is the sum of the first two rows: singular.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 2.0]);
        let (p, v) = dense_pattern(&a);
        let mut bordered = BorderedLdlt::new(1);
        bordered.analyze(&p).unwrap();
        assert_eq!(bordered.factor(&p, &v), Err(SingularPivot { index: 2 }));
        let mut x = vec![1.0; 3];
        bordered.solve_in_place(&mut x);
        assert!(x.iter().all(|v| v.is_nan()), "no solve without a factorization");
        // A border as large as the matrix is refused.
        assert!(BorderedLdlt::new(3).analyze(&p).is_err());
    }

    /// A random matrix with a symmetric positive definite leading block and a diagonal border
    /// whose every column is `λ_e` times its row, `λ_e/d_e < 0` so that the Schur complement
    /// stays positive definite; `skew` adds `skew` to one entry of the last border column.
    fn eliminable_matrix(rng: &mut SplitMix64, n: usize, r: usize, skew: f64) -> DMatrix<f64> {
        let s = n - r;
        let b0 = DMatrix::from_fn(s, s, |_, _| rng.uniform(-1.0, 1.0));
        let mut m = DMatrix::zeros(n, n);
        m.view_mut((0, 0), (s, s))
            .copy_from(&(&b0 * b0.transpose() + DMatrix::identity(s, s) * (s as f64)));
        for e in 0..r {
            let d = rng.uniform(0.5, 2.0) * if e % 2 == 0 { 1.0 } else { -1.0 };
            let lambda = -d.signum() * rng.uniform(0.2, 3.0);
            m[(s + e, s + e)] = d;
            // A support of two or three indices of the leading block.
            for _ in 0..3 {
                let i = (rng.uniform(0.0, 1.0) * s as f64) as usize % s;
                let c = rng.uniform(-1.0, 1.0);
                m[(s + e, i)] = c;
                m[(i, s + e)] = lambda * c;
            }
        }
        if skew != 0.0 {
            let i = (0..s).find(|&i| m[(i, n - 1)] != 0.0).unwrap();
            m[(i, n - 1)] += skew;
        }
        m
    }

    #[test]
    fn eliminated_ldlt_agrees_with_the_dense_lu_both_ways() {
        let mut rng = SplitMix64::new(13);
        for (n, r) in [(2usize, 1usize), (6, 2), (17, 3), (40, 12)] {
            let a = eliminable_matrix(&mut rng, n, r, 0.0);
            let (p, v) = sparse_pattern(&a);
            let k = 3;
            let rhs: Vec<f64> = (0..n * k).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut dense = factored(DenseLu::default(), &p, &v);
            let mut eliminated = factored(EliminatedLdlt::new(r), &p, &v);
            for transpose in [false, true] {
                let (mut x, mut y, mut many) = (rhs.clone(), rhs.clone(), rhs.clone());
                if transpose {
                    dense.solve_transpose_many_in_place(&mut x, k);
                    y.chunks_exact_mut(n)
                        .for_each(|c| eliminated.solve_transpose_in_place(c));
                    eliminated.solve_transpose_many_in_place(&mut many, k);
                } else {
                    dense.solve_many_in_place(&mut x, k);
                    y.chunks_exact_mut(n).for_each(|c| eliminated.solve_in_place(c));
                    eliminated.solve_many_in_place(&mut many, k);
                }
                let m = if transpose { a.transpose() } else { a.clone() };
                for (col, b) in y.chunks_exact(n).zip(rhs.chunks_exact(n)) {
                    let residual = &m * nalgebra::DVector::from_column_slice(col)
                        - nalgebra::DVector::from_column_slice(b);
                    assert!(
                        residual.amax() < 1e-12,
                        "n = {n}, r = {r}: residual {}",
                        residual.amax()
                    );
                }
                for ((x, y), z) in x.iter().zip(&y).zip(&many) {
                    approx::assert_relative_eq!(x, y, max_relative = 1e-10, epsilon = 1e-12);
                    approx::assert_abs_diff_eq!(y, z, epsilon = 1e-13);
                }
            }
        }
    }

    #[test]
    fn eliminated_ldlt_refuses_what_it_cannot_eliminate() {
        let mut rng = SplitMix64::new(17);
        // A border column that is not a multiple of its row: refused at the factorization,
        // naming the border index, and no solve without a factorization.
        let a = eliminable_matrix(&mut rng, 9, 2, 0.5);
        let (p, v) = sparse_pattern(&a);
        let mut eliminated = EliminatedLdlt::new(2);
        eliminated.analyze(&p).unwrap();
        assert_eq!(eliminated.factor(&p, &v), Err(SingularPivot { index: 8 }));
        let mut x = vec![1.0; 9];
        eliminated.solve_in_place(&mut x);
        assert!(x.iter().all(|v| v.is_nan()), "no solve without a factorization");
        // A proportional border still factors after the refusal.
        let a = eliminable_matrix(&mut rng, 9, 2, 0.0);
        let (p, v) = sparse_pattern(&a);
        eliminated.analyze(&p).unwrap();
        assert_eq!(eliminated.factor(&p, &v), Ok(()));
        // A zero diagonal entry of the border.
        let mut z = a.clone();
        z[(7, 7)] = 0.0;
        let (pz, vz) = sparse_pattern(&z);
        assert_eq!(eliminated.factor(&pz, &vz), Err(SingularPivot { index: 7 }));
        // The full pattern couples the two border rows: D is not diagonal.
        let (full, _) = dense_pattern(&a);
        assert_eq!(
            EliminatedLdlt::new(2).analyze(&full),
            Err(SingularPivot { index: 7 })
        );
        // A factorization without a successful analysis is refused, not a panic.
        let mut unanalyzed = EliminatedLdlt::new(2);
        assert!(unanalyzed.factor(&p, &v).is_err());
        assert!(unanalyzed.analyze(&full).is_err());
        assert!(unanalyzed.factor(&p, &v).is_err());
        // A NaN in a border column is refused.
        let mut nan = v.clone();
        let b_slot = p.col_ptr[8]; // the first entry of the last border column
        nan[b_slot] = f64::NAN;
        assert!(eliminated.factor(&p, &nan).is_err());
        assert!(EliminatedLdlt::new(0).analyze(&p).is_err());
        assert!(EliminatedLdlt::new(9).analyze(&p).is_err());
    }

    #[test]
    fn reports_the_dependent_column() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 1.0, 0.0, 1.0]);
        let err = solve_with(&mut DenseLu::default(), &a, &[1.0, 2.0, 3.0]).unwrap_err();
        assert_eq!(err, SingularPivot { index: 2 });
    }

    #[test]
    fn structurally_singular_sparse_matrix_is_an_error() {
        // Column 1 is empty.
        let p = CscPattern {
            n: 2,
            col_ptr: vec![0, 2, 2],
            row_idx: vec![0, 1],
        };
        let mut s = SparseLu::default();
        let r = s.analyze(&p).and_then(|_| s.factor(&p, &[1.0, 2.0]));
        assert!(r.is_err());
    }
}
