//! Single-input single-output state-space models.

use nalgebra::{Complex, DMatrix, DVector, Hessenberg};

use super::modes::{check, eigenvalues, HessenbergLu};
use super::tf::{realisation_step, step_count};
use super::{LtiError, PiPlant};

/// `ẋ = A·x + B·u`, `y = C·x + D·u` (one input, one output), with `A = Q·H·Qᵀ` reduced to Hessenberg
/// form once so that `G(s) = C·(sI − A)⁻¹·B + D = (C·Q)·(sI − H)⁻¹·(Qᵀ·B) + D` costs `O(n²)` per `s`
/// (a Hessenberg LU) instead of `O(n³)`: a frequency scan of a linearised grid model stays cheap.
///
/// ```
/// use hvdcflow::lti::{margins, Complex, StateSpace};
/// use nalgebra::{DMatrix, DVector};
/// // ẋ = −2x + u, y = 4x: 4/(s + 2).
/// let g = StateSpace::new(DMatrix::from_element(1, 1, -2.0), DVector::from_element(1, 1.0),
///     DVector::from_element(1, 4.0), 0.0)?;
/// let want = Complex::new(4.0, 0.0) / Complex::new(2.0, 2.0);
/// assert!((g.freq(2.0) - want).norm() < 1e-15);
/// let m = margins(|w| g.freq(w), 1e-2, 1e3)?;
/// assert!((m.gain_crossover_rad_s.unwrap() - 12f64.sqrt()).abs() < 1e-9); // |4/(jω + 2)| = 1
/// # Ok::<(), hvdcflow::lti::LtiError>(())
/// ```
#[derive(Debug, Clone)]
pub struct StateSpace {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: DVector<f64>,
    d: f64,
    h: DMatrix<f64>,
    qb: Vec<Complex<f64>>,
    cq: Vec<f64>,
}

impl StateSpace {
    /// The model `(A, B, C, D)`: `A` n×n, `B` and `C` of length n (`C` as a column), `D` a scalar.
    ///
    /// # Errors
    /// [`LtiError::NotSquare`], [`LtiError::DimensionMismatch`], [`LtiError::NonFiniteEntry`] (in
    /// `A`) or [`LtiError::NonFiniteValue`] (in `b`, `c`, `d`).
    pub fn new(a: DMatrix<f64>, b: DVector<f64>, c: DVector<f64>, d: f64) -> Result<Self, LtiError> {
        check(&a)?;
        let n = a.nrows();
        for (what, v) in [("b", &b), ("c", &c)] {
            if v.len() != n {
                return Err(LtiError::DimensionMismatch {
                    what,
                    expected: n,
                    found: v.len(),
                });
            }
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(LtiError::NonFiniteValue { what, index, value });
            }
        }
        if !d.is_finite() {
            return Err(LtiError::NonFiniteValue {
                what: "d",
                index: 0,
                value: d,
            });
        }
        let (h, qb, cq) = if n == 0 {
            (DMatrix::zeros(0, 0), Vec::new(), Vec::new())
        } else {
            let (q, h) = Hessenberg::new(a.clone()).unpack();
            let qb = (q.transpose() * &b)
                .iter()
                .map(|&x| Complex::new(x, 0.0))
                .collect();
            let cq = (q.transpose() * &c).iter().copied().collect();
            (h, qb, cq)
        };
        Ok(StateSpace {
            a,
            b,
            c,
            d,
            h,
            qb,
            cq,
        })
    }

    /// The number of states `n`.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// `G(s) = C·(sI − A)⁻¹·B + D` (NaN or infinite at an eigenvalue of `A`).
    pub fn eval(&self, s: Complex<f64>) -> Complex<f64> {
        if self.order() == 0 {
            return Complex::new(self.d, 0.0);
        }
        // (sI − H)·z = Qᵀ·B  ⇔  (H − sI)·z = −Qᵀ·B.
        let lu = HessenbergLu::new(&self.h, s, 0.0);
        let mut z: Vec<Complex<f64>> = self.qb.iter().map(|x| -x).collect();
        lu.solve(&mut z);
        self.cq.iter().zip(&z).map(|(c, z)| z * *c).sum::<Complex<f64>>() + self.d
    }

    /// The frequency response `G(jω)`.
    pub fn freq(&self, omega_rad_s: f64) -> Complex<f64> {
        self.eval(Complex::new(0.0, omega_rad_s))
    }

    /// `G(0) = D − C·A⁻¹·B` (NaN or infinite if `A` is singular).
    pub fn dc_gain(&self) -> f64 {
        self.eval(Complex::new(0.0, 0.0)).re
    }

    /// The poles: the eigenvalues of `A` (see [`eigenvalues`](super::eigenvalues)).
    ///
    /// # Errors
    /// [`LtiError::NoConvergence`].
    pub fn poles(&self) -> Result<Vec<Complex<f64>>, LtiError> {
        eigenvalues(&self.a)
    }

    /// The unit-step response from `x = 0`, as [`Tf::step_response`](super::Tf::step_response):
    /// exact zero-order hold of the balanced `(A, B, C, D)`.
    ///
    /// # Errors
    /// As [`Tf::step_response`](super::Tf::step_response).
    pub fn step_response(&self, t_end_s: f64, dt_s: f64) -> Result<Vec<(f64, f64)>, LtiError> {
        let steps = step_count(t_end_s, dt_s)?;
        realisation_step(self.a.clone(), &self.b, &self.c, self.d, dt_s, steps)
    }
}

impl PiPlant for StateSpace {
    /// `K = D − C·A⁻¹·B`, and `T_ar = −G'(0)/K = C·A⁻²·B/K` (`G'(s) = −C·(sI − A)⁻²·B`).
    fn first_order_model(&self) -> Result<(f64, f64), LtiError> {
        if self.order() == 0 {
            return Ok((self.d, 0.0));
        }
        let lu = self.a.clone().lu();
        let (Some(x), true) = (lu.solve(&self.b), lu.is_invertible()) else {
            return Err(LtiError::TuningUnsupported {
                reason: "A is singular: the plant has no finite DC gain".into(),
            });
        };
        let x2 = lu.solve(&x).unwrap_or_else(|| x.clone() * f64::NAN);
        let k = self.d - self.c.dot(&x);
        Ok((k, self.c.dot(&x2) / k))
    }

    /// The loop in state space, states `(x, z)` with `z' = r − y`, `u = kp·(r − y) + ki·z`, and
    /// `g = 1/(1 + D·kp)` from solving `y = C·x + D·u` for `y`:
    /// `ẋ = (A − g·kp·B·C)·x + g·ki·B·z + g·kp·B·r`, `ż = −g·C·x − g·D·ki·z + g·r`,
    /// `y = g·C·x + g·D·ki·z + g·D·kp·r`.
    fn pi_loop_step(&self, kp: f64, ki: f64, t_end_s: f64, dt_s: f64) -> Option<Vec<(f64, f64)>> {
        let n = self.order();
        let g = 1.0 / (1.0 + self.d * kp);
        if !g.is_finite() {
            return None;
        }
        let mut a = DMatrix::zeros(n + 1, n + 1);
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = self.a[(i, j)] - g * kp * self.b[i] * self.c[j];
            }
            a[(i, n)] = g * ki * self.b[i];
            a[(n, i)] = -g * self.c[i];
        }
        a[(n, n)] = -g * self.d * ki;
        let b = DVector::from_fn(n + 1, |i, _| if i < n { g * kp * self.b[i] } else { g });
        let c = DVector::from_fn(n + 1, |i, _| if i < n { g * self.c[i] } else { g * self.d * ki });
        if !eigenvalues(&a).ok()?.iter().all(|l| l.re < 0.0) {
            return None;
        }
        realisation_step(a, &b, &c, g * self.d * kp, dt_s, step_count(t_end_s, dt_s).ok()?).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lti::Tf;

    /// A two-mass, three-spring chain with dampers: x = (x1, x2, v1, v2), force on mass 1, output
    /// the position of mass 2; and its transfer function written out by hand.
    fn chain() -> (StateSpace, Tf) {
        let (m1, m2, k1, k2, k3, c1, c2) = (1.0, 2.0, 3.0, 5.0, 1.0, 0.2, 0.1);
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(4, 4, &[
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
            -(k1 + k2) / m1, k2 / m1, -c1 / m1, 0.0,
            k2 / m2, -(k2 + k3) / m2, 0.0, -c2 / m2,
        ]);
        let b = DVector::from_column_slice(&[0.0, 0.0, 1.0 / m1, 0.0]);
        let c = DVector::from_column_slice(&[0.0, 1.0, 0.0, 0.0]);
        // X2/F = k2/((m1s² + c1s + k1 + k2)(m2s² + c2s + k2 + k3) − k2²).
        let p1 = [k1 + k2, c1, m1];
        let p2 = [k2 + k3, c2, m2];
        let mut den = vec![0.0; 5];
        for i in 0..3 {
            for j in 0..3 {
                den[i + j] += p1[i] * p2[j];
            }
        }
        den[0] -= k2 * k2;
        (
            StateSpace::new(a, b, c, 0.0).unwrap(),
            Tf::new([k2], den).unwrap(),
        )
    }

    #[test]
    fn frequency_response_dc_gain_and_poles_match_the_transfer_function() {
        let (ss, tf) = chain();
        for w in [0.0, 0.3, 1.0, 1.7, 2.2, 10.0, 1e3] {
            let (a, b) = (ss.freq(w), tf.freq(w));
            assert!((a - b).norm() < 1e-12 * b.norm().max(1e-6), "ω = {w}: {a} vs {b}");
        }
        let s = Complex::new(-0.3, 1.1);
        assert!((ss.eval(s) - tf.eval(s)).norm() < 1e-12 * tf.eval(s).norm());
        assert!((ss.dc_gain() - tf.dc_gain()).abs() < 1e-14);
        let (mut p, mut q) = (ss.poles().unwrap(), tf.poles().unwrap());
        for v in [&mut p, &mut q] {
            v.sort_by(|x, y| x.im.total_cmp(&y.im));
        }
        assert!(
            p.iter().zip(&q).all(|(x, y)| (x - y).norm() < 1e-10),
            "{p:?} vs {q:?}"
        );
    }

    #[test]
    fn step_response_matches_the_transfer_functions() {
        let (ss, tf) = chain();
        let (a, b) = (
            ss.step_response(20.0, 0.01).unwrap(),
            tf.step_response(20.0, 0.01).unwrap(),
        );
        assert_eq!(a.len(), b.len());
        assert!(a
            .iter()
            .zip(&b)
            .all(|(x, y)| x.0 == y.0 && (x.1 - y.1).abs() < 1e-12));
        // A feedthrough alone.
        let g = StateSpace::new(DMatrix::zeros(0, 0), DVector::zeros(0), DVector::zeros(0), 2.5).unwrap();
        assert_eq!(g.freq(3.0), Complex::new(2.5, 0.0));
        assert!(g.step_response(1.0, 0.5).unwrap().iter().all(|&(_, y)| y == 2.5));
    }

    #[test]
    fn tune_pi_on_a_state_space_plant_gives_the_transfer_function_answer() {
        // ẋ = −x/τ + u, y = (K/τ)·x + 0: K/(τs + 1); and the chain with a feedthrough added.
        let (k, tau) = (2.0, 0.5);
        let lag = StateSpace::new(
            DMatrix::from_element(1, 1, -1.0 / tau),
            DVector::from_element(1, 1.0),
            DVector::from_element(1, k / tau),
            0.0,
        )
        .unwrap();
        let (a, b) = (
            crate::lti::tune_pi(&lag, 0.2, 0.02).unwrap(),
            crate::lti::tune_pi(&Tf::first_order(k, tau).unwrap(), 0.2, 0.02).unwrap(),
        );
        assert!(
            (a.kp - b.kp).abs() < 1e-12 * b.kp && (a.ki - b.ki).abs() < 1e-12 * b.ki,
            "{a:?} {b:?}"
        );
        assert!((a.settling_s - b.settling_s).abs() < 1e-9 && (a.overshoot - b.overshoot).abs() < 1e-9);
        // With D ≠ 0 the loop's algebraic part is solved: same step response as the Tf loop.
        let (ss, tf) = chain();
        let ss = StateSpace::new(ss.a.clone(), ss.b.clone(), ss.c.clone(), 0.3).unwrap();
        let tf = tf.parallel(&Tf::gain(0.3).unwrap()).unwrap();
        let (x, y) = (
            ss.pi_loop_step(0.1, 0.3, 30.0, 0.01),
            tf.pi_loop_step(0.1, 0.3, 30.0, 0.01),
        );
        assert_eq!((x.is_some(), y.is_some()), (true, true));
        let (x, y) = (x.unwrap(), y.unwrap());
        assert!(
            x.iter().zip(&y).all(|(p, q)| (p.1 - q.1).abs() < 1e-10),
            "{:?} vs {:?}",
            &x[..3],
            &y[..3]
        );
        assert_eq!(ss.first_order_model().unwrap().0, ss.dc_gain());
        // Both forms agree on which gains destabilise the loop.
        for (kp, ki) in [(0.5, 0.8), (2.0, 0.5), (0.05, 3.0)] {
            let (x, y) = (
                ss.pi_loop_step(kp, ki, 1.0, 0.01),
                tf.pi_loop_step(kp, ki, 1.0, 0.01),
            );
            assert_eq!(x.is_some(), y.is_some(), "kp = {kp}, ki = {ki}");
        }
    }

    #[test]
    fn bad_models_are_errors() {
        let a = DMatrix::from_element(2, 2, 1.0);
        let v = DVector::from_element(2, 1.0);
        assert_eq!(
            StateSpace::new(a.clone(), DVector::zeros(3), v.clone(), 0.0).unwrap_err(),
            LtiError::DimensionMismatch {
                what: "b",
                expected: 2,
                found: 3
            }
        );
        let mut c = v.clone();
        c[1] = f64::NAN;
        assert!(matches!(
            StateSpace::new(a.clone(), v.clone(), c, 0.0),
            Err(LtiError::NonFiniteValue {
                what: "c",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            StateSpace::new(a, v.clone(), v.clone(), f64::INFINITY),
            Err(LtiError::NonFiniteValue { what: "d", .. })
        ));
        assert!(matches!(
            StateSpace::new(DMatrix::zeros(2, 1), v.clone(), v, 0.0),
            Err(LtiError::NotSquare { .. })
        ));
    }
}
