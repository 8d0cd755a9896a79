//! Polynomials with real coefficients in ascending powers: `p[0] + p[1]·s + …`.

use nalgebra::{Complex, DMatrix};

use super::{modes::eigenvalues, LtiError};

/// Drops the highest-power zero coefficients, keeping at least one coefficient.
pub(crate) fn trim(mut p: Vec<f64>) -> Vec<f64> {
    while p.len() > 1 && p[p.len() - 1] == 0.0 {
        p.pop();
    }
    if p.is_empty() {
        p.push(0.0);
    }
    p
}

/// Whether every coefficient is zero.
pub(crate) fn is_zero(p: &[f64]) -> bool {
    p.iter().all(|&c| c == 0.0)
}

/// Degree of a trimmed polynomial (0 for a constant, also for the zero polynomial).
pub(crate) fn degree(p: &[f64]) -> usize {
    p.len().saturating_sub(1)
}

/// `p·q`.
pub(crate) fn mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; p.len() + q.len() - 1];
    for (i, &a) in p.iter().enumerate() {
        for (j, &b) in q.iter().enumerate() {
            r[i + j] += a * b;
        }
    }
    trim(r)
}

/// `p + q`.
pub(crate) fn add(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; p.len().max(q.len())];
    for (i, &a) in p.iter().enumerate() {
        r[i] += a;
    }
    for (i, &b) in q.iter().enumerate() {
        r[i] += b;
    }
    trim(r)
}

/// `p(s)` by Horner's rule.
pub(crate) fn eval(p: &[f64], s: Complex<f64>) -> Complex<f64> {
    p.iter().rev().fold(Complex::new(0.0, 0.0), |acc, &c| acc * s + c)
}

/// The roots of `p` (trimmed, not the zero polynomial): `s = 0` exactly for each zero low-order
/// coefficient, the rest the eigenvalues of the companion matrix of the remaining polynomial
/// (first row `−p[m−1..0]/p[m]`, ones on the subdiagonal). Sorted by real part, descending.
pub(crate) fn roots(p: &[f64]) -> Result<Vec<Complex<f64>>, LtiError> {
    let zeros = p.iter().take_while(|&&c| c == 0.0).count().min(degree(p));
    let q = &p[zeros..];
    let m = degree(q);
    let mut out = vec![Complex::new(0.0, 0.0); zeros];
    if m > 0 {
        let lead = q[m];
        let companion = DMatrix::from_fn(m, m, |i, j| {
            if i == 0 {
                -q[m - 1 - j] / lead
            } else if i == j + 1 {
                1.0
            } else {
                0.0
            }
        });
        out.extend(eigenvalues(&companion)?);
    }
    out.sort_by(|a, b| b.re.total_cmp(&a.re).then(b.im.total_cmp(&a.im)));
    Ok(out)
}
