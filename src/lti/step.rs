//! Step-response metrics and a PI tuner.

use super::{LtiError, Tf};

fn bad(reason: impl Into<String>) -> LtiError {
    LtiError::BadSamples {
        reason: reason.into(),
    }
}

/// First value, last value and `A = y∞ − y0` of finite samples with a nonzero step.
fn step_ends(samples: &[(f64, f64)]) -> Result<(f64, f64, f64), LtiError> {
    if samples.len() < 2 {
        return Err(bad(format!("{} samples: need at least 2", samples.len())));
    }
    if let Some((i, &(t, y))) = samples
        .iter()
        .enumerate()
        .find(|(_, (t, y))| !(t.is_finite() && y.is_finite()))
    {
        return Err(bad(format!("sample {i} (t = {t} s, y = {y}) is not finite")));
    }
    let (y0, yf) = (samples[0].1, samples[samples.len() - 1].1);
    let amplitude = yf - y0;
    if amplitude == 0.0 {
        return Err(bad(format!(
            "first and last samples are equal (y = {y0}): no step to measure"
        )));
    }
    Ok((y0, yf, amplitude))
}

/// The settling time, in s after the first sample: when `|y − y∞|` leaves `band·|y∞ − y0|` for the
/// last time (`y0`, `y∞` the first and last samples; linear interpolation between samples; `0` if it
/// never leaves). `band = 0.02` is the usual 2 % band. The samples must run until the response has
/// settled, since the last one is taken as the final value.
///
/// # Errors
/// [`LtiError::BadSamples`] with fewer than 2 samples, a non-finite sample or no step;
/// [`LtiError::InvalidArgument`] unless `0 < band < 1`.
pub fn settling_time_s(samples: &[(f64, f64)], band: f64) -> Result<f64, LtiError> {
    if !(band > 0.0 && band < 1.0) {
        return Err(LtiError::InvalidArgument {
            name: "band",
            value: band,
            reason: "must be in (0, 1)",
        });
    }
    let (_, yf, amplitude) = step_ends(samples)?;
    let tol = band * amplitude.abs();
    let t0 = samples[0].0;
    let Some(k) = samples.iter().rposition(|&(_, y)| (y - yf).abs() > tol) else {
        return Ok(0.0);
    };
    // k < last, since the last sample is the final value. e(θ) = e_k + (e_{k+1} − e_k)·θ = ±tol.
    let ((ta, ya), (tb, yb)) = (samples[k], samples[k + 1]);
    let (ea, eb) = (ya - yf, yb - yf);
    let theta = (ea - tol * ea.signum()) / (ea - eb);
    Ok(ta + (tb - ta) * theta - t0)
}

/// The overshoot past the final value, as a fraction of the step: `max(0, max (y − y∞)·sign A)/|A|`
/// with `A = y∞ − y0` (`y0`, `y∞` the first and last samples).
///
/// # Errors
/// [`LtiError::BadSamples`] with fewer than 2 samples, a non-finite sample or no step.
pub fn overshoot(samples: &[(f64, f64)]) -> Result<f64, LtiError> {
    let (_, yf, amplitude) = step_ends(samples)?;
    let peak = samples
        .iter()
        .map(|&(_, y)| (y - yf) * amplitude.signum())
        .fold(0.0, f64::max);
    Ok(peak / amplitude.abs())
}

/// The gains found by [`tune_pi`] and the closed loop's measured step metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiTuning {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, in 1/s.
    pub ki: f64,
    /// 2 % settling time of the unity-feedback closed loop's step response, in s.
    pub settling_s: f64,
    /// Overshoot of that response (fraction).
    pub overshoot: f64,
}

/// The tuner's step responses run for `HORIZON` target settling times …
const HORIZON: f64 = 6.0;
/// … with this many samples per target settling time.
const PER_SETTLING: f64 = 1000.0;

/// ln 50: a first-order response `1 − e^{−t/τ}` enters the 2 % band at `t = τ·ln 50`.
const LN_50: f64 = 3.912_023_005_428_146;

/// A plant [`tune_pi`] can close a loop around: a [`Tf`] or a [`StateSpace`](super::StateSpace).
pub trait PiPlant {
    /// The DC gain `K = G(0)` and the mean residence time `T_ar = −G'(0)/G(0)` (exact `τ` for
    /// `K/(τs + 1)`); [`LtiError::TuningUnsupported`] if the plant has no such model.
    fn first_order_model(&self) -> Result<(f64, f64), LtiError>;
    /// The unit-step response of the unity-feedback loop `(kp + ki/s)·G` over `[0, t_end_s]`, `None`
    /// if that loop is unstable or cannot be formed.
    fn pi_loop_step(&self, kp: f64, ki: f64, t_end_s: f64, dt_s: f64) -> Option<Vec<(f64, f64)>>;
}

impl PiPlant for Tf {
    fn first_order_model(&self) -> Result<(f64, f64), LtiError> {
        if self.num().len() > self.den().len() {
            return Err(LtiError::TuningUnsupported {
                reason: "the plant is improper".into(),
            });
        }
        // Mean residence time −G'(0)/G(0) = d1/d0 − n1/n0, after cancelling common powers of s.
        let strip = |p: &[f64]| -> Vec<f64> { p.iter().copied().skip_while(|&c| c == 0.0).collect() };
        let (n, d) = (strip(self.num()), strip(self.den()));
        let coef = |p: &[f64], i: usize| p.get(i).copied().unwrap_or(0.0);
        Ok((
            self.dc_gain(),
            coef(&d, 1) / coef(&d, 0) - coef(&n, 1) / coef(&n, 0),
        ))
    }

    fn pi_loop_step(&self, kp: f64, ki: f64, t_end_s: f64, dt_s: f64) -> Option<Vec<(f64, f64)>> {
        let closed = Tf::pi(kp, ki).ok()?.series(self).ok()?.feedback().ok()?;
        if !closed.is_stable().ok()? {
            return None;
        }
        closed.step_response(t_end_s, dt_s).ok()
    }
}

/// Settling time and overshoot of the unity-feedback loop around `kp + ki/s` in series with
/// `plant`: measured on the exact step response over `[0, 6·t_s,target]` with 1,000 samples per
/// target settling time; `None` if the loop is unstable or has not settled (within 1e-4 of its
/// final value 1, which the integral action sets) by the end.
fn closed_loop_metrics(plant: &impl PiPlant, kp: f64, ki: f64, target_s: f64) -> Option<(f64, f64)> {
    let samples = plant.pi_loop_step(kp, ki, HORIZON * target_s, target_s / PER_SETTLING)?;
    let last = samples.last()?.1;
    if (last - 1.0).abs() > 1e-4 {
        return None;
    }
    Some((settling_time_s(&samples, 0.02).ok()?, overshoot(&samples).ok()?))
}

/// PI gains `(kp, ki)` for which the unity-feedback loop `(kp + ki/s)·plant` settles (2 % band) in
/// `settling_s` with at most `overshoot` (a fraction: 0.02 is 2 %). The plant is a [`Tf`] or a
/// [`StateSpace`](super::StateSpace).
///
/// Method (see the module docs): pole placement on the first-order model `K/(τs + 1)` (`K` the DC
/// gain, `τ = −G'(0)/G(0)` the mean residence time, `d1/d0 − n1/n0` for a `Tf`, `C·A⁻²·B/K` for a
/// state-space model, taken as 0 when negative) with the PI zero on the plant pole:
/// `ki = ln 50/(K·t_s)`, `kp = τ·ki`, exact for a first-order plant (closed loop `1/(τ_cl·s + 1)`, no
/// overshoot). If those gains miss the specification on the full plant (settling off by more than 1 %
/// or overshoot above the bound), a Nelder–Mead search on `(ln kp, ln ki)` minimises
/// `ln²(t_s/settling_s)` (plus `1 + 10⁴·(OS − overshoot)²` when the overshoot exceeds its bound, and
/// `10⁻⁶·|x|²` to prefer the pole-placement gains), from the best point of a 9×9 grid spanning a
/// factor `e²` either way of each gain, and stops once settling is within 0.5 %. The returned metrics
/// are measured on the closed loop's exact step response over `6·settling_s` (1,000 samples per
/// `settling_s`); a loop that is unstable or not within 1e-4 of its final value by then is rejected.
///
/// # Errors
/// [`LtiError::InvalidArgument`] unless `settling_s > 0` and `0 ≤ overshoot < 1`;
/// [`LtiError::TuningUnsupported`] if the plant's DC gain is zero or infinite (a PI needs a finite,
/// nonzero one) or the plant is improper; [`LtiError::TuningFailed`] (with the best gains found) if
/// no gains settle within 2 % of `settling_s` with the overshoot bound.
pub fn tune_pi(plant: &impl PiPlant, settling_s: f64, overshoot: f64) -> Result<PiTuning, LtiError> {
    if !(settling_s.is_finite() && settling_s > 0.0) {
        return Err(LtiError::InvalidArgument {
            name: "settling_s",
            value: settling_s,
            reason: "must be > 0",
        });
    }
    if !(overshoot.is_finite() && (0.0..1.0).contains(&overshoot)) {
        return Err(LtiError::InvalidArgument {
            name: "overshoot",
            value: overshoot,
            reason: "must be in [0, 1)",
        });
    }
    let (k, tau) = plant.first_order_model()?;
    if !(k.is_finite() && k != 0.0) {
        return Err(LtiError::TuningUnsupported {
            reason: format!("the plant's DC gain is {k}: need a finite, nonzero one"),
        });
    }
    let tau = if tau.is_finite() { tau.max(0.0) } else { 0.0 };
    let ki0 = LN_50 / (k * settling_s);
    let kp0 = tau * ki0;

    let meets = |m: (f64, f64), tol: f64| (m.0 / settling_s - 1.0).abs() <= tol && m.1 <= overshoot + 1e-9;
    if let Some(m) = closed_loop_metrics(plant, kp0, ki0, settling_s) {
        if meets(m, 0.01) {
            return Ok(PiTuning {
                kp: kp0,
                ki: ki0,
                settling_s: m.0,
                overshoot: m.1,
            });
        }
    }

    // Nelder–Mead on x = (ln(kp/kp_scale), ln(ki/ki0)); the sign of the gains follows K's.
    let kp_scale = if kp0 != 0.0 { kp0 } else { 0.1 * ki0 * settling_s };
    let gains = |x: [f64; 2]| (kp_scale * x[0].exp(), ki0 * x[1].exp());
    let cost = |x: [f64; 2]| -> f64 {
        let (kp, ki) = gains(x);
        match closed_loop_metrics(plant, kp, ki, settling_s) {
            Some((ts, os)) => {
                (ts / settling_s).ln().powi(2)
                    + if os > overshoot {
                        1.0 + 1e4 * (os - overshoot).powi(2)
                    } else {
                        0.0
                    }
                    + 1e-6 * (x[0] * x[0] + x[1] * x[1])
            }
            None => 1e6 + x[0] * x[0] + x[1] * x[1],
        }
    };
    // The search stops at a cost below this: settling within 0.5 % and the overshoot bound held
    // (any excess overshoot costs more than 1).
    const GOOD_ENOUGH: f64 = 2.4e-5;
    // A coarse grid over a factor e² either way of each gain, then Nelder–Mead from its best point.
    let mut start = ([0.0, 0.0], f64::INFINITY);
    'grid: for i in -4..=4 {
        for j in -4..=4 {
            let x = [0.5 * i as f64, 0.5 * j as f64];
            let f = cost(x);
            if f < start.1 {
                start = (x, f);
                if f < GOOD_ENOUGH {
                    break 'grid;
                }
            }
        }
    }
    let x0 = start.0;
    let mut simplex = [x0, [x0[0] + 0.1, x0[1]], [x0[0], x0[1] + 0.1]].map(|x| (cost(x), x));
    for _ in 0..200 {
        simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
        if simplex[0].0 < GOOD_ENOUGH || simplex[2].0 - simplex[0].0 < 1e-12 && simplex[0].0 < 1e5 {
            break;
        }
        let c = [
            (simplex[0].1[0] + simplex[1].1[0]) / 2.0,
            (simplex[0].1[1] + simplex[1].1[1]) / 2.0,
        ];
        let w = simplex[2].1;
        let at = |t: f64| [c[0] + t * (w[0] - c[0]), c[1] + t * (w[1] - c[1])];
        let r = at(-1.0);
        let fr = cost(r);
        if fr < simplex[0].0 {
            let e = at(-2.0);
            let fe = cost(e);
            simplex[2] = if fe < fr { (fe, e) } else { (fr, r) };
        } else if fr < simplex[1].0 {
            simplex[2] = (fr, r);
        } else {
            let (t, f_ref) = if fr < simplex[2].0 {
                (-0.5, fr)
            } else {
                (0.5, simplex[2].0)
            };
            let ct = at(t);
            let fc = cost(ct);
            if fc < f_ref {
                simplex[2] = (fc, ct);
            } else {
                let best = simplex[0].1;
                for v in simplex.iter_mut().skip(1) {
                    v.1 = [(v.1[0] + best[0]) / 2.0, (v.1[1] + best[1]) / 2.0];
                    v.0 = cost(v.1);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (kp, ki) = gains(simplex[0].1);
    match closed_loop_metrics(plant, kp, ki, settling_s) {
        Some(m) if meets(m, 0.02) => Ok(PiTuning {
            kp,
            ki,
            settling_s: m.0,
            overshoot: m.1,
        }),
        other => {
            let (ts, os) = other.unwrap_or((f64::INFINITY, f64::NAN));
            Err(LtiError::TuningFailed {
                target_settling_s: settling_s,
                target_overshoot: overshoot,
                kp,
                ki,
                settling_s: ts,
                overshoot: os,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn first_order_samples(tau: f64, t0: f64, y0: f64, step: f64) -> Vec<(f64, f64)> {
        (0..=20_000)
            .map(|i| i as f64 * tau / 1000.0)
            .map(|t| (t0 + t, y0 + step * (1.0 - (-t / tau).exp())))
            .collect()
    }

    #[test]
    fn first_order_settling_is_tau_ln_50_without_overshoot() {
        let tau = 0.2;
        let s = first_order_samples(tau, 0.0, 0.0, 1.0);
        // The last sample is 1 − e^{−20}: the band is 2 % of that.
        assert!((settling_time_s(&s, 0.02).unwrap() - tau * LN_50).abs() < 1e-6 * tau);
        assert!((settling_time_s(&s, 0.05).unwrap() - tau * 20f64.ln()).abs() < 1e-6 * tau);
        assert_eq!(overshoot(&s).unwrap(), 0.0);
        // A step down at t = 5 s, 0.5 → 0.4: the time is counted from the first sample.
        let s = first_order_samples(tau, 5.0, 0.5, -0.1);
        assert!((settling_time_s(&s, 0.02).unwrap() - tau * LN_50).abs() < 1e-6 * tau);
    }

    #[test]
    fn second_order_overshoot_matches_the_closed_form() {
        // ω²/(s² + 2ζωs + ω²): OS = exp(−ζπ/√(1 − ζ²)), in both step directions.
        for z in [0.1f64, 0.45, 0.7] {
            let w = 5.0;
            let g = Tf::new([w * w], [w * w, 2.0 * z * w, 1.0]).unwrap();
            let y = g.step_response(40.0 / (z * w), 1e-4).unwrap();
            let want = (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
            assert!((overshoot(&y).unwrap() - want).abs() < 1e-6, "ζ = {z}");
            let down: Vec<(f64, f64)> = y.iter().map(|&(t, v)| (t, 0.5 - 0.1 * v)).collect();
            assert!((overshoot(&down).unwrap() - want).abs() < 1e-6, "ζ = {z}");
        }
    }

    #[test]
    fn settling_is_the_last_exit_from_the_band() {
        // Outside the band until t = 1 (linear 0 → 1 at t = 1 s … no: 0 → 1.5), then back in:
        // y = 1.5 at t = 1, then 1.0 from t = 2 on; the last exit is at y = 1.02 on the way down.
        let s: Vec<(f64, f64)> = vec![
            (0.0, 0.0),
            (1.0, 1.5),
            (2.0, 1.0),
            (3.0, 1.0),
            (4.0, 1.03),
            (5.0, 1.0),
            (6.0, 1.0),
        ];
        // Between (4, 1.03) and (5, 1.0): |y − 1| = 0.02 at t = 4 + 1/3.
        assert!((settling_time_s(&s, 0.02).unwrap() - (4.0 + 1.0 / 3.0)).abs() < 1e-12);
        assert!((overshoot(&s).unwrap() - 0.5).abs() < 1e-15);
        // Never outside the band after the first sample… the first sample is always outside.
        assert!((settling_time_s(&[(0.0, 0.0), (1.0, 1.0)], 0.02).unwrap() - 0.98).abs() < 1e-12);
    }

    #[test]
    fn bad_samples_are_errors() {
        assert!(matches!(
            settling_time_s(&[(0.0, 1.0)], 0.02),
            Err(LtiError::BadSamples { .. })
        ));
        assert!(matches!(
            overshoot(&[(0.0, 1.0), (1.0, 1.0)]),
            Err(LtiError::BadSamples { .. })
        ));
        let e = overshoot(&[(0.0, 0.0), (1.0, f64::NAN), (2.0, 1.0)]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "step samples: sample 1 (t = 1 s, y = NaN) is not finite"
        );
        assert!(matches!(
            settling_time_s(&[(0.0, 0.0), (1.0, 1.0)], 0.0),
            Err(LtiError::InvalidArgument { .. })
        ));
    }

    #[test]
    fn tune_pi_places_the_pole_of_a_first_order_plant() {
        // K/(τs + 1) with the PI zero on the plant pole: closed loop 1/(τ_cl·s + 1), τ_cl = τ/(K·kp),
        // 2 % settling τ_cl·ln 50 = t_s ⇒ kp = τ·ln 50/(K·t_s), ki = kp/τ, no overshoot.
        let (k, tau, ts) = (2.0, 0.5, 0.2);
        let plant = Tf::first_order(k, tau).unwrap();
        let r = tune_pi(&plant, ts, 0.02).unwrap();
        assert!((r.kp - tau * LN_50 / (k * ts)).abs() < 1e-12);
        assert!((r.ki - LN_50 / (k * ts)).abs() < 1e-12);
        assert!((r.settling_s - ts).abs() < 1e-6 * ts, "{r:?}");
        assert!(r.overshoot < 1e-9, "{r:?}");
        // A negative plant gain gives negative gains.
        let r = tune_pi(&Tf::first_order(-k, tau).unwrap(), ts, 0.02).unwrap();
        assert!((r.kp + tau * LN_50 / (k * ts)).abs() < 1e-12 && (r.settling_s - ts).abs() < 1e-6 * ts);
    }

    /// The closed loop's metrics measured independently (finer samples, longer horizon).
    fn measured(plant: &Tf, r: &PiTuning) -> (f64, f64) {
        let cl = Tf::pi(r.kp, r.ki)
            .unwrap()
            .series(plant)
            .unwrap()
            .feedback()
            .unwrap();
        let y = cl
            .step_response(30.0 * r.settling_s, r.settling_s / 20_000.0)
            .unwrap();
        (settling_time_s(&y, 0.02).unwrap(), overshoot(&y).unwrap())
    }

    #[test]
    fn tune_pi_meets_the_specification_on_a_plant_with_delay() {
        // Two lags and a Padé delay: the first-order model misses, the search corrects.
        let plant = Tf::first_order(1.5, 0.05)
            .unwrap()
            .series(&Tf::first_order(1.0, 0.02).unwrap())
            .unwrap()
            .series(&Tf::pade2(0.01).unwrap())
            .unwrap();
        for (ts, os) in [(0.2, 0.02), (0.3, 0.1)] {
            let r = tune_pi(&plant, ts, os).unwrap();
            assert!(
                (r.settling_s / ts - 1.0).abs() <= 0.02 && r.overshoot <= os + 1e-9,
                "{r:?}"
            );
            let (ts_m, os_m) = measured(&plant, &r);
            assert!((ts_m - r.settling_s).abs() < 1e-4 * ts, "{r:?}: measured {ts_m}");
            assert!((os_m - r.overshoot).abs() < 1e-5, "{r:?}: measured {os_m}");
        }
    }

    #[test]
    fn tune_pi_rejects_what_it_cannot_tune() {
        let integrator = Tf::new([1.0], [0.0, 1.0]).unwrap();
        assert!(matches!(
            tune_pi(&integrator, 0.2, 0.02),
            Err(LtiError::TuningUnsupported { .. })
        ));
        let plant = Tf::first_order(1.0, 0.1).unwrap();
        assert!(matches!(
            tune_pi(&plant, 0.0, 0.02),
            Err(LtiError::InvalidArgument {
                name: "settling_s",
                ..
            })
        ));
        assert!(matches!(
            tune_pi(&plant, 0.2, -0.1),
            Err(LtiError::InvalidArgument {
                name: "overshoot",
                ..
            })
        ));
        // A 1 s delay cannot settle in 0.1 s.
        let slow = plant.series(&Tf::pade2(1.0).unwrap()).unwrap();
        assert!(matches!(
            tune_pi(&slow, 0.1, 0.02),
            Err(LtiError::TuningFailed { .. })
        ));
    }
}
