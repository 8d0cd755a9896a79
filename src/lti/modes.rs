//! Eigenvalues, eigenvectors and participation factors of a dense real matrix.

use nalgebra::linalg::balancing::balance_parlett_reinsch;
use nalgebra::{Complex, DMatrix, DVector, Hessenberg, Schur};

use super::LtiError;

/// One mode of `ẋ = A·x`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// The eigenvalue `λ`, in 1/s.
    pub eigenvalue: Complex<f64>,
    /// `|Im λ|/(2π)`, in Hz.
    pub frequency_hz: f64,
    /// `ζ = −Re λ/|λ|` (1 for a decaying real mode, negative when unstable, 0 for `λ = 0`).
    pub damping_ratio: f64,
    /// Participation factor of each state (index as in `A`): `|l_k·r_k| / Σ_k |l_k·r_k|`, summing
    /// to 1, with `r` the right and `l` the left eigenvector.
    pub participation: Vec<f64>,
}

/// `a` square with finite entries.
pub(crate) fn check(a: &DMatrix<f64>) -> Result<(), LtiError> {
    if a.nrows() != a.ncols() {
        return Err(LtiError::NotSquare {
            rows: a.nrows(),
            cols: a.ncols(),
        });
    }
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let value = a[(i, j)];
            if !value.is_finite() {
                return Err(LtiError::NonFiniteEntry {
                    row: i,
                    col: j,
                    value,
                });
            }
        }
    }
    Ok(())
}

/// `(B, c)` with `B = D⁻¹·(A/c)·D`: `A` divided by the power of two `c` that puts its largest entry in
/// `[1, 2)` (exact; it keeps the balancing's squared norms from overflowing, on which nalgebra's
/// balancing never ends), then the diagonal `D` of Parlett–Reinsch balancing. The eigenvalues of `A`
/// are `c` times those of `B`; the participation factors are the same.
/// Balances `m` in place (`m ← D⁻¹·m·D`) and returns `D`'s diagonal, overflow-safe as [`balanced`]
/// (the balancing is invariant under scaling by a power of two).
pub(crate) fn balance(m: &mut DMatrix<f64>) -> DVector<f64> {
    let (b, c, d) = balanced_with_diagonal(m);
    *m = b * c;
    d
}

/// `(B, c)` with `B = D⁻¹·(A/c)·D`: `A` divided by the power of two `c` that puts its largest entry in
/// `[1, 2)` (exact; it keeps the balancing's squared norms from overflowing, on which nalgebra's
/// balancing never ends), then the diagonal `D` of Parlett–Reinsch balancing. The eigenvalues of `A`
/// are `c` times those of `B`; the participation factors are the same.
fn balanced(a: &DMatrix<f64>) -> (DMatrix<f64>, f64) {
    let (b, c, _) = balanced_with_diagonal(a);
    (b, c)
}

/// [`balanced`] and `D`'s diagonal.
fn balanced_with_diagonal(a: &DMatrix<f64>) -> (DMatrix<f64>, f64, DVector<f64>) {
    let max = a.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    let c = if max > 0.0 { max.log2().floor().exp2() } else { 1.0 };
    let mut b = a / c;
    let d = balance_parlett_reinsch(&mut b);
    (b, c, d)
}

/// Eigenvalues of a matrix that is square, finite and already balanced.
fn schur_eigenvalues(b: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, LtiError> {
    let n = b.nrows();
    if b.iter().all(|&x| x == 0.0) {
        // (nalgebra's Schur scales by the largest entry: 0/0 for the zero matrix.)
        return Ok(vec![Complex::new(0.0, 0.0); n]);
    }
    // nalgebra counts QR sweeps; LAPACK's dhseqr allows 30 per eigenvalue.
    let max_sweeps = 30 * n.max(10);
    if let Some(s) = Schur::try_new(b.clone(), f64::EPSILON, max_sweeps) {
        return Ok(s.complex_eigenvalues().iter().copied().collect());
    }
    // nalgebra's QR iteration has no exceptional shifts, and deflates a subdiagonal entry relative
    // to its two diagonal neighbours only: it stalls on some orthogonal matrices (the 6×6 cyclic
    // shift) and when both neighbours tend to zero. QR is shift-invariant: on B + σI with
    // σ = 2·‖B‖∞ every diagonal entry tends to at least ‖B‖∞, the test becomes the usual one
    // relative to the norm, and the symmetry that stalls it is broken.
    let sigma = 2.0
        * b.row_iter()
            .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max);
    let shifted = b + DMatrix::identity(n, n) * sigma;
    let s = Schur::try_new(shifted, f64::EPSILON, max_sweeps).ok_or(LtiError::NoConvergence { n })?;
    Ok(s.complex_eigenvalues().iter().map(|l| l - sigma).collect())
}

/// The eigenvalues of a square real matrix (balanced, then nalgebra's real Schur decomposition), in
/// the order of the Schur form (a complex pair is adjacent, positive imaginary part first).
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, LtiError> {
    check(a)?;
    let (b, c) = balanced(a);
    Ok(schur_eigenvalues(&b)?.into_iter().map(|l| l * c).collect())
}

/// An LU factorisation with partial pivoting of `H − μI`, `H` upper Hessenberg: one multiplier per
/// column, `O(n²)`. Row-major.
pub(crate) struct HessenbergLu {
    n: usize,
    u: Vec<Complex<f64>>,
    swap: Vec<bool>,
    mult: Vec<Complex<f64>>,
}

impl HessenbergLu {
    /// Factorises `H − μI`; a pivot smaller than `tiny` is replaced by `tiny` (the matrix is singular
    /// to working precision when `μ` is an eigenvalue, which inverse iteration wants).
    pub(crate) fn new(h: &DMatrix<f64>, mu: Complex<f64>, tiny: f64) -> Self {
        let n = h.nrows();
        let mut u = vec![Complex::new(0.0, 0.0); n * n];
        for i in 0..n {
            for j in i.saturating_sub(1)..n {
                u[i * n + j] =
                    Complex::new(h[(i, j)], 0.0) - if i == j { mu } else { Complex::new(0.0, 0.0) };
            }
        }
        let mut swap = vec![false; n];
        let mut mult = vec![Complex::new(0.0, 0.0); n];
        for k in 0..n {
            if k + 1 < n && u[(k + 1) * n + k].norm() > u[k * n + k].norm() {
                swap[k] = true;
                for j in k..n {
                    u.swap(k * n + j, (k + 1) * n + j);
                }
            }
            if u[k * n + k].norm() < tiny {
                u[k * n + k] = Complex::new(tiny, 0.0);
            }
            if k + 1 < n {
                let m = u[(k + 1) * n + k] / u[k * n + k];
                mult[k] = m;
                u[(k + 1) * n + k] = Complex::new(0.0, 0.0);
                for j in k + 1..n {
                    let ukj = u[k * n + j];
                    u[(k + 1) * n + j] -= m * ukj;
                }
            }
        }
        HessenbergLu { n, u, swap, mult }
    }

    /// Overwrites `b` with `(H − μI)⁻¹·b`.
    pub(crate) fn solve(&self, b: &mut [Complex<f64>]) {
        let n = self.n;
        for k in 0..n.saturating_sub(1) {
            if self.swap[k] {
                b.swap(k, k + 1);
            }
            let bk = b[k];
            b[k + 1] -= self.mult[k] * bk;
        }
        for i in (0..n).rev() {
            let row = &self.u[i * n..(i + 1) * n];
            let s = b[i]
                - row[i + 1..]
                    .iter()
                    .zip(&b[i + 1..])
                    .map(|(u, x)| u * x)
                    .sum::<Complex<f64>>();
            b[i] = s / row[i];
        }
    }
}

/// Scales `v` so that its largest entry has modulus 1; `false` if `v` is zero or not finite.
fn normalise(v: &mut [Complex<f64>]) -> bool {
    let m = v.iter().map(|x| x.norm()).fold(0.0, f64::max);
    if !(m.is_finite() && m > 0.0) {
        return false;
    }
    v.iter_mut().for_each(|x| *x /= m);
    true
}

/// An eigenvector of the upper Hessenberg `h` for the eigenvalue `mu` by inverse iteration (three
/// solves from a start vector that depends on `seed`, so that repeated eigenvalues get different
/// vectors of their eigenspace).
fn inverse_iteration(
    h: &DMatrix<f64>,
    mu: Complex<f64>,
    tiny: f64,
    seed: usize,
) -> Option<Vec<Complex<f64>>> {
    let n = h.nrows();
    let lu = HessenbergLu::new(h, mu, tiny);
    let mut v: Vec<Complex<f64>> = (0..n)
        .map(|i| Complex::new(1.0 + 0.5 * ((i * (seed + 1)) as f64 * 0.7).sin(), 0.0))
        .collect();
    for _ in 0..3 {
        lu.solve(&mut v);
        if !normalise(&mut v) {
            return None;
        }
    }
    Some(v)
}

/// `Q·v` for a real `Q` and a complex `v`.
fn mul_real(q: &DMatrix<f64>, v: &[Complex<f64>]) -> Vec<Complex<f64>> {
    (0..q.nrows())
        .map(|i| v.iter().enumerate().map(|(j, &x)| x * q[(i, j)]).sum())
        .collect()
}

/// The modes of `ẋ = A·x`, sorted by damping ratio ascending (least damped first), then by imaginary
/// part descending (a complex pair is listed twice, `+jω` first, with the same participations).
///
/// Eigenvalues by balancing and the real Schur form (see [`eigenvalues`]); right and left
/// eigenvectors by inverse iteration on the Hessenberg forms `B = Q·H·Qᵀ` and `Bᵀ = P·Hₜ·Pᵀ` of the
/// balanced `B` (the left eigenvectors of `B` are the right ones of `Bᵀ`; the participation
/// factors are the same for `A` and `B`). `O(n³)` once, `O(n²)` per eigenvalue.
///
/// ```
/// use hvdcflow::lti::modes;
/// use nalgebra::DMatrix;
/// // m·x'' + c·x' + k·x = 0 with m = 1, c = 0.4, k = 4: ω_n = 2 rad/s, ζ = c/(2·√(k·m)) = 0.1.
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]);
/// let m = modes(&a)?;
/// assert!((m[0].damping_ratio - 0.1).abs() < 1e-12);
/// assert!((m[0].eigenvalue.norm() - 2.0).abs() < 1e-12);
/// # Ok::<(), hvdcflow::lti::LtiError>(())
/// ```
pub fn modes(a: &DMatrix<f64>) -> Result<Vec<Mode>, LtiError> {
    check(a)?;
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let (b, c) = balanced(a);
    let lambdas = schur_eigenvalues(&b)?;
    let (q, h) = Hessenberg::new(b.clone()).unpack();
    let (p, ht) = Hessenberg::new(b.transpose()).unpack();
    let norm = b.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let tiny = if norm > 0.0 {
        f64::EPSILON * norm
    } else {
        f64::MIN_POSITIVE.sqrt()
    };
    let mut out = Vec::with_capacity(n);
    // The last complex eigenvalue with Im > 0 and its participations: its conjugate, next in the
    // Schur order, has the conjugate eigenvectors and so the same participations.
    let mut pair: Option<(Complex<f64>, Vec<f64>)> = None;
    for (idx, &lambda) in lambdas.iter().enumerate() {
        let reuse = pair
            .as_ref()
            .filter(|(mu, _)| lambda.im < 0.0 && *mu == lambda.conj());
        let participation = match reuse {
            Some((_, part)) => part.clone(),
            None => {
                let mu = if lambda.im < 0.0 { lambda.conj() } else { lambda };
                let right = inverse_iteration(&h, mu, tiny, idx).map(|z| mul_real(&q, &z));
                let left = inverse_iteration(&ht, mu, tiny, idx + n).map(|z| mul_real(&p, &z));
                let (Some(r), Some(l)) = (right, left) else {
                    return Err(LtiError::NoConvergence { n });
                };
                let weights: Vec<f64> = l.iter().zip(&r).map(|(x, y)| (x * y).norm()).collect();
                let total: f64 = weights.iter().sum();
                if !(total.is_finite() && total > 0.0) {
                    return Err(LtiError::NoConvergence { n });
                }
                let part: Vec<f64> = weights.iter().map(|w| w / total).collect();
                if mu.im > 0.0 {
                    pair = Some((mu, part.clone()));
                }
                part
            }
        };
        let lambda = lambda * c;
        let modulus = lambda.norm();
        out.push(Mode {
            eigenvalue: lambda,
            frequency_hz: lambda.im.abs() / (2.0 * std::f64::consts::PI),
            damping_ratio: if modulus > 0.0 { -lambda.re / modulus } else { 0.0 },
            participation,
        });
    }
    out.sort_by(|x, y| {
        x.damping_ratio
            .total_cmp(&y.damping_ratio)
            .then(y.eigenvalue.im.total_cmp(&x.eigenvalue.im))
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: Complex<f64>, b: Complex<f64>, tol: f64) -> bool {
        (a - b).norm() <= tol
    }

    #[test]
    fn mass_spring_damper_has_its_damping_ratio_and_natural_frequency() {
        // m·x'' + c·x' + k·x = 0, state (x, v): ω_n = √(k/m), ζ = c/(2√(k·m)).
        let (m, c, k): (f64, f64, f64) = (2.0, 0.8, 8.0);
        let (wn, zeta) = ((k / m).sqrt(), c / (2.0 * (k * m).sqrt()));
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -c / m]);
        let found = modes(&a).unwrap();
        assert_eq!(found.len(), 2);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        assert!(close(found[0].eigenvalue, Complex::new(-zeta * wn, wd), 1e-13));
        assert!(close(found[1].eigenvalue, Complex::new(-zeta * wn, -wd), 1e-13));
        for md in &found {
            assert!((md.damping_ratio - 0.1).abs() < 1e-13);
            assert!((md.frequency_hz - wd / (2.0 * PI)).abs() < 1e-13);
            // Companion form: r = (1, λ), l = (λ + 2ζω_n, 1), |l_1 r_1| = |l_2 r_2| = ω_n.
            assert!(
                md.participation.iter().all(|p| (p - 0.5).abs() < 1e-12),
                "{:?}",
                md.participation
            );
        }
    }

    /// Block diagonal [−1] ⊕ [[0, 1], [−4, −0.4]] ⊕ [[−3, 1], [0, −5]], states permuted by `perm`
    /// (state `i` of the block form is state `perm[i]` of the matrix).
    fn blocks(perm: [usize; 5]) -> DMatrix<f64> {
        let b = DMatrix::from_row_slice(
            5,
            5,
            &[
                -1.0, 0.0, 0.0, 0.0, 0.0, //
                0.0, 0.0, 1.0, 0.0, 0.0, //
                0.0, -4.0, -0.4, 0.0, 0.0, //
                0.0, 0.0, 0.0, -3.0, 1.0, //
                0.0, 0.0, 0.0, 0.0, -5.0,
            ],
        );
        let mut a = DMatrix::zeros(5, 5);
        for i in 0..5 {
            for j in 0..5 {
                a[(perm[i], perm[j])] = b[(i, j)];
            }
        }
        a
    }

    #[test]
    fn block_diagonal_participations_are_those_of_each_block() {
        let perm = [3, 0, 4, 1, 2];
        let found = modes(&blocks(perm)).unwrap();
        // Sorted by ζ: the pair (ζ = 0.1, ω_n = 2) first, then the three real modes (ζ = 1).
        assert!(close(
            found[0].eigenvalue,
            Complex::new(-0.2, (4.0f64 - 0.04).sqrt()),
            1e-13
        ));
        assert!(close(found[1].eigenvalue, found[0].eigenvalue.conj(), 0.0));
        // Expected participation in block-form states: the pair 1/2, 1/2 on its two states (the
        // companion form above); −1 all on state 0; for [[a, b], [0, d]] the mode a has r = (1, 0) and
        // mode d has l = (0, 1): all on one state each.
        let expected = |lambda: Complex<f64>| -> [f64; 5] {
            if lambda.im != 0.0 {
                [0.0, 0.5, 0.5, 0.0, 0.0]
            } else if (lambda.re + 1.0).abs() < 1e-9 {
                [1.0, 0.0, 0.0, 0.0, 0.0]
            } else if (lambda.re + 3.0).abs() < 1e-9 {
                [0.0, 0.0, 0.0, 1.0, 0.0]
            } else {
                [0.0, 0.0, 0.0, 0.0, 1.0]
            }
        };
        let mut reals: Vec<f64> = found[2..].iter().map(|m| m.eigenvalue.re).collect();
        reals.sort_by(f64::total_cmp);
        assert!(
            reals
                .iter()
                .zip([-5.0, -3.0, -1.0])
                .all(|(x, y)| (x - y).abs() < 1e-12),
            "{reals:?}"
        );
        for md in &found {
            let want = expected(md.eigenvalue);
            for i in 0..5 {
                assert!((md.participation[perm[i]] - want[i]).abs() < 1e-10, "{md:?}");
            }
            assert!(md.damping_ratio == 1.0 || (md.damping_ratio - 0.1).abs() < 1e-13);
        }
    }

    #[test]
    fn real_eigenvalues_have_no_frequency_and_unstable_modes_come_first() {
        // Symmetric [[−2, 1], [1, −2]] ⊕ [0.5]: λ = −1, −3 (l = r = (1, ±1)/√2, p = 1/2, 1/2) and +0.5.
        let a = DMatrix::from_row_slice(3, 3, &[-2.0, 1.0, 0.0, 1.0, -2.0, 0.0, 0.0, 0.0, 0.5]);
        let found = modes(&a).unwrap();
        assert!(close(found[0].eigenvalue, Complex::new(0.5, 0.0), 1e-14));
        assert_eq!((found[0].damping_ratio, found[0].frequency_hz), (-1.0, 0.0));
        assert!((found[0].participation[2] - 1.0).abs() < 1e-15 && found[0].participation[0] < 1e-15);
        for md in &found[1..] {
            assert_eq!((md.damping_ratio, md.frequency_hz), (1.0, 0.0));
            assert!((md.participation[0] - 0.5).abs() < 1e-12 && md.participation[2] < 1e-15);
        }
        let mut re: Vec<f64> = found[1..].iter().map(|m| m.eigenvalue.re).collect();
        re.sort_by(f64::total_cmp);
        assert!((re[0] + 3.0).abs() < 1e-13 && (re[1] + 1.0).abs() < 1e-13);
    }

    #[test]
    fn undamped_and_zero_eigenvalues_converge() {
        // Zero diagonal: ±j, ±2j (ζ = 0) and a nilpotent 2×2 Jordan block (λ = 0 twice).
        let mut a = DMatrix::zeros(6, 6);
        a[(0, 1)] = 1.0;
        a[(1, 0)] = -1.0;
        a[(2, 3)] = 2.0;
        a[(3, 2)] = -2.0;
        a[(4, 5)] = 1.0;
        let found = modes(&a).unwrap();
        let mut im: Vec<f64> = found.iter().map(|m| m.eigenvalue.im).collect();
        im.sort_by(f64::total_cmp);
        for (x, y) in im.iter().zip([-2.0, -1.0, 0.0, 0.0, 1.0, 2.0]) {
            assert!((x - y).abs() < 1e-12, "{im:?}");
        }
        assert!(found
            .iter()
            .all(|m| m.damping_ratio.abs() < 1e-12 && m.eigenvalue.re.abs() < 1e-12));
        assert_eq!(
            eigenvalues(&DMatrix::zeros(3, 3)).unwrap(),
            vec![Complex::new(0.0, 0.0); 3]
        );
        assert!(modes(&DMatrix::zeros(0, 0)).unwrap().is_empty());
    }

    #[test]
    fn a_dense_120_state_matrix_keeps_its_trace_invariants() {
        // Σλ = tr A and Σλ² = tr A², on a pseudo-random stable-ish matrix.
        let n = 120;
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let a = DMatrix::from_fn(n, n, |i, j| rnd() - if i == j { 3.0 } else { 0.0 });
        let found = modes(&a).unwrap();
        assert_eq!(found.len(), n);
        let s1: Complex<f64> = found.iter().map(|m| m.eigenvalue).sum();
        let s2: Complex<f64> = found.iter().map(|m| m.eigenvalue * m.eigenvalue).sum();
        assert!(
            close(s1, Complex::new(a.trace(), 0.0), 1e-9 * n as f64),
            "{s1} vs {}",
            a.trace()
        );
        assert!(close(s2, Complex::new((&a * &a).trace(), 0.0), 1e-8 * n as f64));
        for w in found.windows(2) {
            assert!(w[0].damping_ratio <= w[1].damping_ratio);
        }
        for md in &found {
            assert!((md.participation.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(md.participation.iter().all(|p| *p >= 0.0));
        }
    }

    #[test]
    fn a_nilpotent_companion_matrix_converges() {
        // The companion matrix of s⁴ (ones on the subdiagonal): λ = 0 four times, defective, where
        // QR with zero shifts only permutes; the computed eigenvalues are O(ε^{1/4}) from 0.
        let a = DMatrix::from_fn(4, 4, |i, j| if i == j + 1 { 1.0 } else { 0.0 });
        let l = eigenvalues(&a).unwrap();
        assert_eq!(l.len(), 4);
        assert!(l.iter().all(|x| x.norm() < 1e-3), "{l:?}");
        let found = modes(&a).unwrap();
        assert!(found
            .iter()
            .all(|m| (m.participation.iter().sum::<f64>() - 1.0).abs() < 1e-12));
    }

    #[test]
    fn the_cyclic_permutation_of_order_6_converges_through_the_shifted_rerun() {
        // The 6×6 cyclic shift (orthogonal, already Hessenberg) stalls nalgebra's QR iteration,
        // which has no exceptional shifts; the rerun on A + σI converges. λ = e^{jπk/3}, k = 0..5.
        let n = 6;
        let a = DMatrix::from_fn(n, n, |i, j| {
            if i == j + 1 || (i == 0 && j == n - 1) {
                1.0
            } else {
                0.0
            }
        });
        assert!(Schur::try_new(balanced(&a).0, f64::EPSILON, 30 * n.max(10)).is_none());
        let mut angles: Vec<f64> = eigenvalues(&a)
            .unwrap()
            .iter()
            .inspect(|l| assert!((l.norm() - 1.0).abs() < 1e-12, "{l}"))
            .map(|l| (l.arg() + 0.1).rem_euclid(2.0 * PI) - 0.1)
            .collect();
        angles.sort_by(f64::total_cmp);
        for (k, x) in angles.iter().enumerate() {
            assert!((x - k as f64 * PI / 3.0).abs() < 1e-12, "{angles:?}");
        }
        // Each mode involves every state equally (the eigenvectors are the Fourier vectors).
        for m in modes(&a).unwrap() {
            assert!(
                m.participation.iter().all(|p| (p - 1.0 / 6.0).abs() < 1e-10),
                "{m:?}"
            );
        }
    }

    #[test]
    fn huge_and_tiny_scales_give_scaled_eigenvalues() {
        // λ(c·A) = c·λ(A) for the mass-spring-damper (ζ = 0.1, ω_n = 2) at c = 10^±200.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]);
        for c in [1e200, 1e-200] {
            let found = modes(&(&a * c)).unwrap();
            assert!(
                (found[0].eigenvalue / c - Complex::new(-0.2, 0.04f64.mul_add(-1.0, 4.0).sqrt())).norm()
                    < 1e-13
            );
            assert!((found[0].damping_ratio - 0.1).abs() < 1e-13);
            assert!(found[0].participation.iter().all(|p| (p - 0.5).abs() < 1e-12));
        }
    }

    #[test]
    fn bad_matrices_are_errors() {
        let mut a = DMatrix::from_element(3, 3, 1.0);
        a[(1, 2)] = f64::NAN;
        assert!(matches!(
            modes(&a),
            Err(LtiError::NonFiniteEntry { row: 1, col: 2, .. })
        ));
        a[(1, 2)] = f64::NEG_INFINITY;
        assert!(matches!(
            eigenvalues(&a),
            Err(LtiError::NonFiniteEntry { row: 1, col: 2, .. })
        ));
        assert_eq!(
            modes(&DMatrix::zeros(2, 3)),
            Err(LtiError::NotSquare { rows: 2, cols: 3 })
        );
    }
}
