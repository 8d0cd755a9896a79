//! Rational transfer functions.

use nalgebra::{Complex, DMatrix, DVector};

use super::{modes::balance, poly, LtiError};

/// A rational transfer function `N(s)/D(s)`, coefficients in ascending powers of `s`.
///
/// ```
/// use hvdcflow::lti::{Complex, Tf};
/// // PI controller in series with a first-order lag, closed through unity negative feedback.
/// let loop_tf = Tf::pi(2.0, 4.0)?.series(&Tf::first_order(3.0, 0.5)?)?;
/// let closed = loop_tf.feedback()?;
/// assert!((closed.dc_gain() - 1.0).abs() < 1e-12); // integral action
/// let j = Complex::new(0.0, 1.0);
/// let l = loop_tf.eval(j); // L(j·1 rad/s)
/// let want = (2.0 + 4.0 / j) * 3.0 / Complex::new(1.0, 0.5);
/// assert!((l - want).norm() < 1e-12);
/// # Ok::<(), hvdcflow::lti::LtiError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Tf {
    num: Vec<f64>,
    den: Vec<f64>,
}

fn finite(name: &'static str, value: f64) -> Result<f64, LtiError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(LtiError::InvalidArgument {
            name,
            value,
            reason: "must be finite",
        })
    }
}

/// `exp(M)` by scaling and squaring a Taylor series (`‖M/2^s‖₁ ≤ 1/2`, terms to 1e-17 relative).
pub(crate) fn expm(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    let norm = (0..n)
        .map(|j| m.column(j).iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let a = m / 2f64.powi(squarings);
    let mut sum = DMatrix::identity(n, n);
    let mut term = DMatrix::identity(n, n);
    for k in 1..=30 {
        term = &term * &a / k as f64;
        sum += &term;
        if term.iter().map(|x| x.abs()).fold(0.0, f64::max) <= 1e-17 {
            break;
        }
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

impl Tf {
    /// `num(s)/den(s)`, coefficients in ascending powers of `s` (`[1.0, 2.0]` is `1 + 2s`).
    /// Highest-power zeros are dropped; an empty numerator is the zero function.
    ///
    /// # Errors
    /// [`LtiError::NonFiniteCoefficient`], or [`LtiError::ZeroDenominator`] if `den` is empty or all
    /// zeros.
    pub fn new(num: impl Into<Vec<f64>>, den: impl Into<Vec<f64>>) -> Result<Tf, LtiError> {
        let (num, den) = (num.into(), den.into());
        for (polynomial, p) in [("numerator", &num), ("denominator", &den)] {
            if let Some((power, &value)) = p.iter().enumerate().find(|(_, c)| !c.is_finite()) {
                return Err(LtiError::NonFiniteCoefficient {
                    polynomial,
                    power,
                    value,
                });
            }
        }
        if poly::is_zero(&den) {
            return Err(LtiError::ZeroDenominator);
        }
        Ok(Tf {
            num: poly::trim(num),
            den: poly::trim(den),
        })
    }

    /// The numerator's coefficients, ascending powers of `s`.
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// The denominator's coefficients, ascending powers of `s`.
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// The constant `k`.
    ///
    /// # Errors
    /// [`LtiError::NonFiniteCoefficient`] if `k` is not finite.
    pub fn gain(k: f64) -> Result<Tf, LtiError> {
        Tf::new([k], [1.0])
    }

    /// The first-order lag `gain/(tau_s·s + 1)`.
    ///
    /// # Errors
    /// [`LtiError::InvalidArgument`] if an argument is not finite.
    pub fn first_order(gain: f64, tau_s: f64) -> Result<Tf, LtiError> {
        Tf::new([finite("gain", gain)?], [1.0, finite("tau_s", tau_s)?])
    }

    /// The PI controller `kp + ki/s = (ki + kp·s)/s`.
    ///
    /// # Errors
    /// [`LtiError::InvalidArgument`] if a gain is not finite.
    pub fn pi(kp: f64, ki: f64) -> Result<Tf, LtiError> {
        Tf::new([finite("ki", ki)?, finite("kp", kp)?], [0.0, 1.0])
    }

    /// The second-order Padé approximation of the delay `e^{−sT}`:
    /// `(1 − sT/2 + s²T²/12)/(1 + sT/2 + s²T²/12)` (all-pass: `|·| = 1` on the imaginary axis, phase
    /// `−2·atan((ωT/2)/(1 − ω²T²/12))`); `1` for `T = 0`.
    ///
    /// # Errors
    /// [`LtiError::InvalidArgument`] unless `delay_s` is finite and `≥ 0`.
    pub fn pade2(delay_s: f64) -> Result<Tf, LtiError> {
        let t = finite("delay_s", delay_s)?;
        if t < 0.0 {
            return Err(LtiError::InvalidArgument {
                name: "delay_s",
                value: t,
                reason: "must be ≥ 0",
            });
        }
        let t2 = t * t / 12.0;
        Tf::new([1.0, -t / 2.0, t2], [1.0, t / 2.0, t2])
    }

    /// `G(s)` (infinite or NaN at a pole).
    pub fn eval(&self, s: Complex<f64>) -> Complex<f64> {
        poly::eval(&self.num, s) / poly::eval(&self.den, s)
    }

    /// The frequency response `G(jω)`.
    pub fn freq(&self, omega_rad_s: f64) -> Complex<f64> {
        self.eval(Complex::new(0.0, omega_rad_s))
    }

    /// `self·other` (no cancellation of common factors).
    ///
    /// # Errors
    /// [`LtiError::NonFiniteCoefficient`] or [`LtiError::ZeroDenominator`] on overflow/underflow.
    pub fn series(&self, other: &Tf) -> Result<Tf, LtiError> {
        Tf::new(poly::mul(&self.num, &other.num), poly::mul(&self.den, &other.den))
    }

    /// `self + other = (N1·D2 + N2·D1)/(D1·D2)`.
    ///
    /// # Errors
    /// As [`Tf::series`].
    pub fn parallel(&self, other: &Tf) -> Result<Tf, LtiError> {
        let num = poly::add(
            &poly::mul(&self.num, &other.den),
            &poly::mul(&other.num, &self.den),
        );
        Tf::new(num, poly::mul(&self.den, &other.den))
    }

    /// Unity negative feedback around `self`: `G/(1 + G) = N/(D + N)`.
    ///
    /// # Errors
    /// [`LtiError::ZeroDenominator`] if `D + N = 0` (`G = −1`).
    pub fn feedback(&self) -> Result<Tf, LtiError> {
        Tf::new(self.num.clone(), poly::add(&self.den, &self.num))
    }

    /// The poles: roots of the denominator (companion-matrix eigenvalues; see the module docs),
    /// sorted by real part, descending. A constant denominator has none.
    ///
    /// # Errors
    /// [`LtiError::NoConvergence`], or [`LtiError::NonFiniteEntry`] if the companion matrix overflows.
    pub fn poles(&self) -> Result<Vec<Complex<f64>>, LtiError> {
        poly::roots(&self.den)
    }

    /// The zeros: roots of the numerator (none for a constant or zero numerator).
    ///
    /// # Errors
    /// As [`Tf::poles`].
    pub fn zeros(&self) -> Result<Vec<Complex<f64>>, LtiError> {
        if poly::is_zero(&self.num) {
            return Ok(Vec::new());
        }
        poly::roots(&self.num)
    }

    /// `G(0)`, after cancelling the common powers of `s` of numerator and denominator:
    /// `±∞` with a pole at `s = 0` (an integrator), `0` with a zero there.
    pub fn dc_gain(&self) -> f64 {
        if poly::is_zero(&self.num) {
            return 0.0;
        }
        let k = self.num.iter().position(|&c| c != 0.0).unwrap_or(0);
        let l = self.den.iter().position(|&c| c != 0.0).unwrap_or(0);
        match k.cmp(&l) {
            std::cmp::Ordering::Equal => self.num[k] / self.den[l],
            std::cmp::Ordering::Greater => 0.0,
            std::cmp::Ordering::Less => f64::INFINITY * (self.num[k] / self.den[l]).signum(),
        }
    }

    /// Whether every pole has a negative real part.
    ///
    /// # Errors
    /// As [`Tf::poles`].
    pub fn is_stable(&self) -> Result<bool, LtiError> {
        Ok(self.poles()?.iter().all(|p| p.re < 0.0))
    }

    /// The unit-step response `(t_s, y)` at `t = k·dt_s`, `k = 0, 1, …` up to the first sample at or
    /// after `t_end_s` (`y(0)` is the value just after the step: the direct feedthrough).
    ///
    /// Exact discretisation (zero-order hold, exact for a step) of the controllable canonical
    /// realisation of `G = N/D` with `D` made monic: `A` the companion matrix of `D`, `B = e_n`,
    /// `C = N − b_n·D` (strictly proper part), `D_ff = b_n`; `A` balanced by a diagonal similarity
    /// first, then `[[Φ, Γ], [0, 1]] = exp([[A, B], [0, 0]]·Δt)` (Taylor series with scaling and
    /// squaring), `x[k+1] = Φ·x[k] + Γ`. The exponential is accurate relative to `‖A‖`: a pole
    /// `R` times slower than the fastest is resolved to about `R·ε` relative (the tests check a spread of
    /// 10⁴ to 1e-10); for spreads beyond ~10¹², use a realisation in modal form.
    ///
    /// # Errors
    /// [`LtiError::Improper`]; [`LtiError::InvalidArgument`] unless `0 < dt_s ≤ t_end_s`, both
    /// finite, and at most 10⁷ samples; [`LtiError::NonFiniteResult`] if the response overflows.
    pub fn step_response(&self, t_end_s: f64, dt_s: f64) -> Result<Vec<(f64, f64)>, LtiError> {
        let steps = step_count(t_end_s, dt_s)?;
        let (nd, nn) = (poly::degree(&self.den), poly::degree(&self.num));
        if nn > nd && !poly::is_zero(&self.num) {
            return Err(LtiError::Improper {
                num_degree: nn,
                den_degree: nd,
            });
        }
        let n = nd;
        let lead = self.den[n];
        let a: Vec<f64> = self.den.iter().map(|c| c / lead).collect();
        let mut b: Vec<f64> = self.num.iter().map(|c| c / lead).collect();
        b.resize(n + 1, 0.0);
        if a.iter().chain(&b).any(|v| !v.is_finite()) {
            return Err(LtiError::NonFiniteResult {
                what: "step response realisation",
            });
        }
        let d_ff = b[n];
        // ẋ_i = x_{i+1} (i < n−1), ẋ_{n−1} = −Σ a_i·x_i + u; y = Σ c_i·x_i + D_ff·u.
        let am = DMatrix::from_fn(n, n, |i, j| {
            if i + 1 == n {
                -a[j]
            } else if j == i + 1 {
                1.0
            } else {
                0.0
            }
        });
        let bm = DVector::from_fn(n, |i, _| if i + 1 == n { 1.0 } else { 0.0 });
        let cm = DVector::from_fn(n, |i, _| b[i] - d_ff * a[i]);
        realisation_step(am, &bm, &cm, d_ff, dt_s, steps)
    }
}

/// The number of steps `k·dt_s` up to the first at or after `t_end_s`, validated.
pub(crate) fn step_count(t_end_s: f64, dt_s: f64) -> Result<usize, LtiError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(LtiError::InvalidArgument {
            name: "dt_s",
            value: dt_s,
            reason: "must be > 0",
        });
    }
    if !(t_end_s.is_finite() && t_end_s >= dt_s) {
        return Err(LtiError::InvalidArgument {
            name: "t_end_s",
            value: t_end_s,
            reason: "must be ≥ dt_s",
        });
    }
    let steps = (t_end_s / dt_s - 1e-9).ceil();
    if steps > 1e7 {
        return Err(LtiError::InvalidArgument {
            name: "dt_s",
            value: dt_s,
            reason: "gives more than 10^7 samples up to t_end_s",
        });
    }
    Ok(steps as usize)
}

/// The unit-step response of `ẋ = A·x + B·u`, `y = C·x + D·u` from `x = 0` (finite entries):
/// `A` balanced (`S⁻¹·A·S`, `S⁻¹·B`, `C·S`), then the exact zero-order hold
/// `[[Φ, Γ], [0, 1]] = exp([[A, B], [0, 0]]·Δt)`, `x[k+1] = Φ·x[k] + Γ`, for `k = 0..=steps`.
pub(crate) fn realisation_step(
    mut a: DMatrix<f64>,
    b: &DVector<f64>,
    c: &DVector<f64>,
    d: f64,
    dt_s: f64,
    steps: usize,
) -> Result<Vec<(f64, f64)>, LtiError> {
    let n = a.nrows();
    let mut out = Vec::with_capacity(steps + 1);
    if n == 0 {
        out.extend((0..=steps).map(|k| (k as f64 * dt_s, d)));
        return Ok(out);
    }
    let scale = balance(&mut a);
    let mut m = DMatrix::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    for i in 0..n {
        m[(i, n)] = b[i] / scale[i] * dt_s;
    }
    let e = expm(&m);
    // Row-major Φ, Γ and C·S for a plain loop (no allocation per step).
    let phi: Vec<f64> = (0..n * n).map(|k| e[(k / n, k % n)]).collect();
    let gamma: Vec<f64> = (0..n).map(|i| e[(i, n)]).collect();
    let cs: Vec<f64> = (0..n).map(|i| c[i] * scale[i]).collect();
    let (mut x, mut next) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..=steps {
        let y = cs.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>() + d;
        if !y.is_finite() {
            return Err(LtiError::NonFiniteResult {
                what: "step response",
            });
        }
        out.push((k as f64 * dt_s, y));
        for (i, xi) in next.iter_mut().enumerate() {
            *xi = phi[i * n..(i + 1) * n]
                .iter()
                .zip(&x)
                .map(|(a, b)| a * b)
                .sum::<f64>()
                + gamma[i];
        }
        std::mem::swap(&mut x, &mut next);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn j(w: f64) -> Complex<f64> {
        Complex::new(0.0, w)
    }

    #[test]
    fn new_rejects_zero_denominators_and_non_finite_coefficients() {
        assert_eq!(Tf::new([1.0], Vec::<f64>::new()), Err(LtiError::ZeroDenominator));
        assert_eq!(Tf::new([1.0], [0.0, 0.0]), Err(LtiError::ZeroDenominator));
        assert_eq!(
            Tf::new([1.0, f64::NAN], [1.0]).unwrap_err().to_string(),
            "transfer function: numerator coefficient of s^1 = NaN: must be finite"
        );
        assert!(matches!(
            Tf::new([1.0], [1.0, 2.0, f64::INFINITY]),
            Err(LtiError::NonFiniteCoefficient {
                polynomial: "denominator",
                power: 2,
                ..
            })
        ));
        assert!(matches!(
            Tf::first_order(1.0, f64::NAN),
            Err(LtiError::InvalidArgument { name: "tau_s", .. })
        ));
        assert!(matches!(
            Tf::pade2(-1e-3),
            Err(LtiError::InvalidArgument { name: "delay_s", .. })
        ));
        // Highest-power zeros are dropped.
        let g = Tf::new([1.0, 0.0], [2.0, 1.0, 0.0]).unwrap();
        assert_eq!((g.num(), g.den()), (&[1.0][..], &[2.0, 1.0][..]));
    }

    #[test]
    fn constructors_evaluate_to_their_closed_forms() {
        let (k, tau) = (3.0, 0.25);
        let lag = Tf::first_order(k, tau).unwrap();
        let pi = Tf::pi(2.0, 5.0).unwrap();
        for w in [0.1, 1.0, 7.0, 300.0] {
            assert!((lag.freq(w) - k / (1.0 + j(w) * tau)).norm() < 1e-14 * k);
            assert!((pi.freq(w) - (2.0 + 5.0 / j(w))).norm() < 1e-13);
        }
        assert_eq!(
            Tf::gain(-4.0).unwrap().eval(Complex::new(3.0, 1.0)),
            Complex::new(-4.0, 0.0)
        );
    }

    #[test]
    fn pade2_is_all_pass_with_its_closed_form_phase_and_poles() {
        let t = 0.01;
        let p = Tf::pade2(t).unwrap();
        for w in [1.0, 50.0, 200.0, 1000.0, 5000.0] {
            let g = p.freq(w);
            assert!((g.norm() - 1.0).abs() < 1e-14);
            let phase = 2.0 * (-w * t / 2.0).atan2(1.0 - w * w * t * t / 12.0);
            let d = (g.arg() - phase).rem_euclid(2.0 * std::f64::consts::PI);
            assert!(d.min(2.0 * std::f64::consts::PI - d) < 1e-12, "w = {w}");
        }
        // Low frequency: e^{−jωT} to fifth order, phase error (ωT)^5/720.
        let w = 10.0;
        assert!((p.freq(w) - Complex::new(0.0, -w * t).exp()).norm() < (w * t).powi(5) / 700.0);
        // Poles (−3 ± j√3)/T.
        let poles = p.poles().unwrap();
        assert_eq!(poles.len(), 2);
        assert!((poles[0] - Complex::new(-3.0, 3f64.sqrt()) / t).norm() < 1e-10 / t);
        assert!((poles[1] - Complex::new(-3.0, -(3f64.sqrt())) / t).norm() < 1e-10 / t);
        assert_eq!(Tf::pade2(0.0).unwrap(), Tf::gain(1.0).unwrap());
    }

    #[test]
    fn poles_and_zeros_are_the_roots() {
        // (s + 1)(s + 2)(s + 3) = s³ + 6s² + 11s + 6.
        let g = Tf::new([1.0, 1.0], [6.0, 11.0, 6.0, 1.0]).unwrap();
        let p = g.poles().unwrap();
        for (pi, want) in p.iter().zip([-1.0, -2.0, -3.0]) {
            assert!((pi - Complex::new(want, 0.0)).norm() < 1e-12);
        }
        assert_eq!(g.zeros().unwrap(), vec![Complex::new(-1.0, 0.0)]);
        // s·(s² + 2ζω s + ω²), ω = 10, ζ = 0.05: 0 exactly and −ζω ± jω√(1 − ζ²).
        let (w, z) = (10.0, 0.05);
        let g = Tf::new([1.0], [0.0, w * w, 2.0 * z * w, 1.0]).unwrap();
        let p = g.poles().unwrap();
        assert_eq!(p[0], Complex::new(0.0, 0.0));
        let wd = w * (1.0 - z * z).sqrt();
        assert!((p[1] - Complex::new(-z * w, wd)).norm() < 1e-12 * w);
        assert!((p[2] - Complex::new(-z * w, -wd)).norm() < 1e-12 * w);
        assert!(Tf::gain(2.0).unwrap().poles().unwrap().is_empty());
        assert!(Tf::new([0.0], [1.0]).unwrap().zeros().unwrap().is_empty());
        // A triple integrator.
        assert_eq!(
            Tf::new([1.0], [0.0, 0.0, 0.0, 1.0]).unwrap().poles().unwrap(),
            vec![Complex::new(0.0, 0.0); 3]
        );
    }

    #[test]
    fn interconnections_match_their_closed_forms() {
        let (k, tau) = (4.0, 0.5);
        let g = Tf::first_order(k, tau).unwrap();
        // K/(τs + 1 + K): DC gain K/(1 + K), pole −(1 + K)/τ.
        let cl = g.feedback().unwrap();
        assert!((cl.dc_gain() - k / (1.0 + k)).abs() < 1e-15);
        assert!((cl.poles().unwrap()[0] - Complex::new(-(1.0 + k) / tau, 0.0)).norm() < 1e-12);
        // 1/s + 1/(s + 1) = (2s + 1)/(s(s + 1)).
        let integ = Tf::new([1.0], [0.0, 1.0]).unwrap();
        let sum = integ.parallel(&Tf::first_order(1.0, 1.0).unwrap()).unwrap();
        let s = Complex::new(0.3, 2.0);
        assert!((sum.eval(s) - (2.0 * s + 1.0) / (s * (s + 1.0))).norm() < 1e-14);
        let prod = integ.series(&g).unwrap();
        assert!((prod.eval(s) - k / (s * (tau * s + 1.0))).norm() < 1e-14);
        assert_eq!(Tf::gain(-1.0).unwrap().feedback(), Err(LtiError::ZeroDenominator));
    }

    #[test]
    fn dc_gain_cancels_common_powers_of_s() {
        assert_eq!(Tf::first_order(2.5, 3.0).unwrap().dc_gain(), 2.5);
        assert_eq!(Tf::pi(1.0, 2.0).unwrap().dc_gain(), f64::INFINITY);
        assert_eq!(
            Tf::new([0.0, -1.0], [0.0, 0.0, 1.0]).unwrap().dc_gain(),
            f64::NEG_INFINITY
        );
        assert_eq!(Tf::new([0.0, 1.0], [1.0, 1.0]).unwrap().dc_gain(), 0.0);
        assert_eq!(Tf::new([0.0, 3.0], [0.0, 2.0, 1.0]).unwrap().dc_gain(), 1.5);
    }

    #[test]
    fn step_responses_match_their_closed_forms() {
        // K(1 − e^{−t/τ}).
        let (k, tau) = (2.0, 0.3);
        let y = Tf::first_order(k, tau).unwrap().step_response(3.0, 1e-3).unwrap();
        assert_eq!(y.len(), 3001);
        assert!((y[3000].0 - 3.0).abs() < 1e-12);
        for &(t, v) in &y {
            assert!((v - k * (1.0 - (-t / tau).exp())).abs() < 1e-12, "t = {t}");
        }
        // ω²/(s² + 2ζωs + ω²): 1 − e^{−ζωt}(cos ω_d t + ζ/√(1 − ζ²)·sin ω_d t).
        let (w, z): (f64, f64) = (20.0, 0.3);
        let wd = w * (1.0 - z * z).sqrt();
        let y = Tf::new([w * w], [w * w, 2.0 * z * w, 1.0])
            .unwrap()
            .step_response(1.0, 1e-3)
            .unwrap();
        for &(t, v) in &y {
            let exact =
                1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin());
            assert!((v - exact).abs() < 1e-11, "t = {t}");
        }
        // (s + 2)/(s + 1) = 2 − e^{−t}: feedthrough 1 at t = 0⁺.
        let y = Tf::new([2.0, 1.0], [1.0, 1.0])
            .unwrap()
            .step_response(2.0, 0.01)
            .unwrap();
        for &(t, v) in &y {
            assert!((v - (2.0 - (-t).exp())).abs() < 1e-12, "t = {t}");
        }
        // A pure gain.
        assert!(Tf::gain(3.0)
            .unwrap()
            .step_response(0.1, 0.05)
            .unwrap()
            .iter()
            .all(|&(_, v)| v == 3.0));
    }

    #[test]
    fn stiff_step_response_is_exact_at_large_steps() {
        // Poles at −1 and −10⁴ with Δt = 0.01 (100× the fast time constant):
        // 10⁴/((s + 1)(s + 10⁴)) → 1 − (10⁴e^{−t} − e^{−10⁴t})/(10⁴ − 1).
        let a = 1e4;
        let y = Tf::new([a], [a, a + 1.0, 1.0])
            .unwrap()
            .step_response(5.0, 0.01)
            .unwrap();
        for &(t, v) in &y {
            let exact = 1.0 - (a * (-t).exp() - (-a * t).exp()) / (a - 1.0);
            assert!((v - exact).abs() < 1e-10, "t = {t}: {v} vs {exact}");
        }
    }

    #[test]
    fn a_huge_companion_matrix_is_balanced_without_overflow() {
        // den = 1e160 + 1e160·s + s² (monic): companion entries 1e160, whose squares overflow, on
        // which nalgebra's balancing alone never returns. The response is finite; its accuracy is
        // relative to ‖A‖ = 1e160, so the slow pole (−1) is lost here (see `step_response`).
        let g = Tf::new([1.0], [1.0, 1.0, 1e-160]).unwrap();
        let y = g.step_response(1.0, 0.1).unwrap();
        assert_eq!(y.len(), 11);
        assert!(y.iter().all(|(_, v)| v.is_finite()) && y[0].1 == 0.0);
    }

    #[test]
    fn step_response_rejects_bad_arguments() {
        let g = Tf::first_order(1.0, 1.0).unwrap();
        assert!(matches!(
            g.step_response(1.0, 0.0),
            Err(LtiError::InvalidArgument { name: "dt_s", .. })
        ));
        assert!(matches!(
            g.step_response(f64::NAN, 0.1),
            Err(LtiError::InvalidArgument { name: "t_end_s", .. })
        ));
        assert!(matches!(
            g.step_response(1e3, 1e-6),
            Err(LtiError::InvalidArgument { name: "dt_s", .. })
        ));
        let improper = Tf::new([0.0, 0.0, 1.0], [1.0, 1.0]).unwrap();
        assert_eq!(
            improper.step_response(1.0, 0.1),
            Err(LtiError::Improper {
                num_degree: 2,
                den_degree: 1
            })
        );
        // An unstable system overflows into a typed error, not a panic or NaN samples.
        let unstable = Tf::first_order(1.0, -1e-3).unwrap();
        assert!(matches!(
            unstable.step_response(10.0, 0.01),
            Err(LtiError::NonFiniteResult { .. })
        ));
    }
}
