//! The errors of the linear-systems module.

/// What can go wrong in the linear-systems module; each variant names the argument and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LtiError {
    /// A transfer function's denominator is empty or all zeros.
    #[error("transfer function: the denominator is zero")]
    ZeroDenominator,
    /// A transfer-function coefficient is NaN or infinite.
    #[error("transfer function: {polynomial} coefficient of s^{power} = {value}: must be finite")]
    NonFiniteCoefficient {
        /// `"numerator"` or `"denominator"`.
        polynomial: &'static str,
        /// The power of `s` the coefficient multiplies.
        power: usize,
        /// The offending value.
        value: f64,
    },
    /// The numerator's degree exceeds the denominator's: no state-space realisation.
    #[error(
        "transfer function is improper (numerator degree {num_degree} > denominator degree \
         {den_degree}): it has no state-space realisation"
    )]
    Improper {
        /// Degree of the numerator.
        num_degree: usize,
        /// Degree of the denominator.
        den_degree: usize,
    },
    /// A scalar argument is out of its domain.
    #[error("{name} = {value}: {reason}")]
    InvalidArgument {
        /// The argument's name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must be.
        reason: &'static str,
    },
    /// A matrix that must be square is not.
    #[error("matrix is {rows}×{cols}: it must be square")]
    NotSquare {
        /// Number of rows.
        rows: usize,
        /// Number of columns.
        cols: usize,
    },
    /// A matrix entry is NaN or infinite.
    #[error("matrix entry ({row}, {col}) = {value}: must be finite")]
    NonFiniteEntry {
        /// Row of the entry (from 0).
        row: usize,
        /// Column of the entry (from 0).
        col: usize,
        /// The offending value.
        value: f64,
    },
    /// A state-space vector's length does not match the order of `A`.
    #[error("state-space model: {what} has {found} entries, A is {expected}×{expected}")]
    DimensionMismatch {
        /// `"b"` or `"c"`.
        what: &'static str,
        /// The order of `A`.
        expected: usize,
        /// The vector's length.
        found: usize,
    },
    /// A state-space vector entry or the feedthrough is NaN or infinite.
    #[error("state-space model: {what}[{index}] = {value}: must be finite")]
    NonFiniteValue {
        /// `"b"`, `"c"` or `"d"`.
        what: &'static str,
        /// The entry (0 for `d`).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The QR iteration for the eigenvalues did not converge.
    #[error("eigenvalues of the {n}×{n} matrix: the QR iteration did not converge")]
    NoConvergence {
        /// Order of the matrix.
        n: usize,
    },
    /// An open-loop frequency response returned NaN or an infinity.
    #[error("open-loop response at omega = {omega_rad_s} rad/s is {re} + {im}j: must be finite")]
    NonFiniteResponse {
        /// The frequency, in rad/s.
        omega_rad_s: f64,
        /// Real part returned.
        re: f64,
        /// Imaginary part returned.
        im: f64,
    },
    /// Step-response samples cannot be measured.
    #[error("step samples: {reason}")]
    BadSamples {
        /// Why (too few, not finite, no step).
        reason: String,
    },
    /// A computation produced NaN or an infinity (overflow of an unstable or badly scaled system).
    #[error("{what}: the result is not finite (overflow)")]
    NonFiniteResult {
        /// What was being computed.
        what: &'static str,
    },
    /// The PI tuner cannot handle this plant.
    #[error("PI tuning: {reason}")]
    TuningUnsupported {
        /// Why.
        reason: String,
    },
    /// The PI tuner found no gains meeting the specification; the best it found is reported.
    #[error(
        "PI tuning: no gains meet settling {target_settling_s} s with overshoot ≤ {target_overshoot}; \
         best found kp = {kp}, ki = {ki}: settling {settling_s} s, overshoot {overshoot}"
    )]
    TuningFailed {
        /// The settling time asked for, in s.
        target_settling_s: f64,
        /// The overshoot bound asked for (fraction).
        target_overshoot: f64,
        /// Best proportional gain found.
        kp: f64,
        /// Best integral gain found, in 1/s.
        ki: f64,
        /// Its settling time, in s (infinite if unstable or not settled).
        settling_s: f64,
        /// Its overshoot (fraction).
        overshoot: f64,
    },
}
