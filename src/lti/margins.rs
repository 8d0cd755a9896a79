//! Gain and phase margins of an open-loop frequency response.

use std::f64::consts::PI;

use nalgebra::Complex;

use super::LtiError;

/// Stability margins of an open loop `L(jω)` (conventions in the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// `−20·log10|L(jω_pc)|`, in dB, the minimum over all phase crossings; `f64::INFINITY` if the
    /// phase never crosses `−180° + k·360°` in the scanned range.
    pub gain_margin_db: f64,
    /// The phase crossover of [`Margins::gain_margin_db`], in rad/s (`None` without one).
    pub phase_crossover_rad_s: Option<f64>,
    /// `180° + ∠L(jω_gc)` wrapped into `(−180°, 180°]`, in degrees, the minimum over all gain
    /// crossings; `f64::INFINITY` if `|L|` never crosses 1 in the scanned range.
    pub phase_margin_deg: f64,
    /// The gain crossover of [`Margins::phase_margin_deg`], in rad/s (`None` without one).
    pub gain_crossover_rad_s: Option<f64>,
}

/// `x` wrapped into `(−π, π]`.
fn wrap(x: f64) -> f64 {
    let y = x.rem_euclid(2.0 * PI);
    if y > PI {
        y - 2.0 * PI
    } else {
        y
    }
}

/// A scanned frequency: `ω`, `L(jω)` and the unwrapped phase in rad.
#[derive(Clone, Copy)]
struct Point {
    omega: f64,
    l: Complex<f64>,
    phase: f64,
}

/// Points per decade of the base scan.
const PER_DECADE: f64 = 100.0;
/// An interval is halved (in `log ω`) while the phase moves more than this between its ends …
const MAX_PHASE_STEP_RAD: f64 = PI / 8.0;
/// … or `ln|L|` moves more than this.
const MAX_LOG_MAG_STEP: f64 = 0.25;
/// At most this many halvings of a base interval.
const MAX_DEPTH: u32 = 30;

struct Scan<'a> {
    f: &'a dyn Fn(f64) -> Complex<f64>,
    points: Vec<Point>,
}

impl Scan<'_> {
    fn at(&self, omega: f64) -> Result<Complex<f64>, LtiError> {
        let l = (self.f)(omega);
        if l.re.is_finite() && l.im.is_finite() {
            Ok(l)
        } else {
            Err(LtiError::NonFiniteResponse {
                omega_rad_s: omega,
                re: l.re,
                im: l.im,
            })
        }
    }

    /// Appends the points of `(last point, omega_b]`, halving where the response moves fast.
    fn extend_to(&mut self, omega_b: f64, l_b: Complex<f64>, depth: u32) -> Result<(), LtiError> {
        let Some(&a) = self.points.last() else {
            return Ok(()); // the scan starts with a point
        };
        let dphase = wrap(l_b.arg() - a.l.arg());
        let dmag = (l_b.norm().ln() - a.l.norm().ln()).abs();
        if depth < MAX_DEPTH && (dphase.abs() > MAX_PHASE_STEP_RAD || dmag > MAX_LOG_MAG_STEP) {
            let mid = (a.omega * omega_b).sqrt();
            let l_mid = self.at(mid)?;
            self.extend_to(mid, l_mid, depth + 1)?;
            return self.extend_to(omega_b, l_b, depth + 1);
        }
        if omega_b <= a.omega {
            return Ok(()); // an included frequency equal to a grid point
        }
        self.points.push(Point {
            omega: omega_b,
            l: l_b,
            phase: a.phase + dphase,
        });
        Ok(())
    }

    /// The unwrapped phase at `omega` inside the interval starting at `a`.
    fn phase_near(&self, a: &Point, omega: f64) -> Result<(f64, Complex<f64>), LtiError> {
        let l = self.at(omega)?;
        Ok((a.phase + wrap(l.arg() - a.l.arg()), l))
    }

    /// Bisection in `log ω` on `[a, b]` for the switch of `side(ω, L, phase)`; returns `ω` and `L`.
    fn bisect(
        &self,
        a: &Point,
        b: &Point,
        side: impl Fn(Complex<f64>, f64) -> bool,
    ) -> Result<(f64, Complex<f64>), LtiError> {
        let side_a = side(a.l, a.phase);
        let (mut lo, mut hi) = (a.omega, b.omega);
        let mut l_hi = b.l;
        for _ in 0..100 {
            if hi / lo - 1.0 < 1e-14 {
                break;
            }
            let mid = (lo * hi).sqrt();
            let (phase, l) = self.phase_near(a, mid)?;
            if side(l, phase) == side_a {
                lo = mid;
            } else {
                hi = mid;
                l_hi = l;
            }
        }
        let omega = (lo * hi).sqrt();
        let l = self.at(omega).unwrap_or(l_hi);
        Ok((omega, l))
    }
}

/// The gain and phase margins of the open loop `open_loop(ω) = L(jω)` on
/// `[omega_min_rad_s, omega_max_rad_s]`: a scan of 100 log-spaced points per decade, each interval
/// halved (up to 30 times) while the phase moves more than 22.5° or `|L|` more than 28 % across it,
/// the phase unwrapped from its principal value at `omega_min_rad_s`, every crossing refined by
/// bisection in `log ω` to a relative width of 1e-14; the minimum over all crossings (see the module
/// docs for the conventions).
///
/// ```
/// use hvdcflow::lti::{margins, Complex};
/// // Integrator plus delay, L = K·e^{−jωT}/(jω): ω_gc = K, PM = 90° − K·T·180°/π,
/// // ω_pc = π/(2T), GM = 20·log10(π/(2·K·T)).
/// let (k, t) = (2.0, 0.1);
/// let m = margins(|w| k * Complex::new(0.0, -w * t).exp() / Complex::new(0.0, w), 1e-2, 1e3)?;
/// assert!((m.phase_margin_deg - (90.0 - k * t * 180.0 / std::f64::consts::PI)).abs() < 1e-9);
/// assert!((m.gain_margin_db - 20.0 * (std::f64::consts::PI / (2.0 * k * t)).log10()).abs() < 1e-9);
/// # Ok::<(), hvdcflow::lti::LtiError>(())
/// ```
///
/// # Errors
/// [`LtiError::InvalidArgument`] unless `0 < omega_min_rad_s < omega_max_rad_s`, both finite;
/// [`LtiError::NonFiniteResponse`] if `open_loop` returns NaN or an infinity at a scanned frequency.
pub fn margins(
    open_loop: impl Fn(f64) -> Complex<f64>,
    omega_min_rad_s: f64,
    omega_max_rad_s: f64,
) -> Result<Margins, LtiError> {
    margins_including(open_loop, omega_min_rad_s, omega_max_rad_s, &[])
}

/// [`margins`] with the frequencies `include_rad_s` added to the base scan (those outside the range
/// are ignored). A lightly damped pole pair is refined on by itself (its phase swings by 180°), but a
/// peak narrower than the scan's 2.3 % spacing whose phase and magnitude come back by the next point
/// (a pole pair next to a zero pair) is not seen: pass the natural frequencies `|λ|` of the lightly
/// damped modes (from [`modes`](super::modes)) to be sure.
///
/// # Errors
/// As [`margins`], and [`LtiError::InvalidArgument`] if an entry of `include_rad_s` is not finite.
pub fn margins_including(
    open_loop: impl Fn(f64) -> Complex<f64>,
    omega_min_rad_s: f64,
    omega_max_rad_s: f64,
    include_rad_s: &[f64],
) -> Result<Margins, LtiError> {
    if let Some(&bad) = include_rad_s.iter().find(|w| !w.is_finite()) {
        return Err(LtiError::InvalidArgument {
            name: "include_rad_s",
            value: bad,
            reason: "must be finite",
        });
    }
    if !(omega_min_rad_s.is_finite() && omega_min_rad_s > 0.0) {
        return Err(LtiError::InvalidArgument {
            name: "omega_min_rad_s",
            value: omega_min_rad_s,
            reason: "must be finite and > 0",
        });
    }
    if !(omega_max_rad_s.is_finite() && omega_max_rad_s > omega_min_rad_s) {
        return Err(LtiError::InvalidArgument {
            name: "omega_max_rad_s",
            value: omega_max_rad_s,
            reason: "must be finite and > omega_min_rad_s",
        });
    }
    let mut scan = Scan {
        f: &open_loop,
        points: Vec::new(),
    };
    let l0 = scan.at(omega_min_rad_s)?;
    scan.points.push(Point {
        omega: omega_min_rad_s,
        l: l0,
        phase: l0.arg(),
    });
    let decades = (omega_max_rad_s / omega_min_rad_s).log10();
    let n = (decades * PER_DECADE).ceil().max(1.0) as usize;
    let mut grid: Vec<f64> = (1..n)
        .map(|i| omega_min_rad_s * 10f64.powf(decades * i as f64 / n as f64))
        .chain(
            include_rad_s
                .iter()
                .copied()
                .filter(|&w| w > omega_min_rad_s && w < omega_max_rad_s),
        )
        .collect();
    grid.sort_by(f64::total_cmp);
    grid.push(omega_max_rad_s);
    for omega in grid {
        let l = scan.at(omega)?;
        scan.extend_to(omega, l, 0)?;
    }

    let mut out = Margins {
        gain_margin_db: f64::INFINITY,
        phase_crossover_rad_s: None,
        phase_margin_deg: f64::INFINITY,
        gain_crossover_rad_s: None,
    };
    for pair in scan.points.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        // Gain crossings: |L| passes 1.
        if (a.l.norm() > 1.0) != (b.l.norm() > 1.0) {
            let (omega, l) = scan.bisect(a, b, |l, _| l.norm() > 1.0)?;
            let phase = a.phase + wrap(l.arg() - a.l.arg());
            let pm = wrap(phase + PI).to_degrees();
            if pm < out.phase_margin_deg {
                out.phase_margin_deg = pm;
                out.gain_crossover_rad_s = Some(omega);
            }
        }
        // Phase crossings: the unwrapped phase passes −π + 2πm for some integer m.
        let (ca, cb) = (
            ((a.phase + PI) / (2.0 * PI)).floor(),
            ((b.phase + PI) / (2.0 * PI)).floor(),
        );
        let (lo, hi) = (ca.min(cb) as i64, ca.max(cb) as i64);
        for m in lo + 1..=hi {
            let target = -PI + 2.0 * PI * m as f64;
            let (omega, l) = scan.bisect(a, b, |_, phase| phase >= target)?;
            let gm = -20.0 * l.norm().log10();
            if gm < out.gain_margin_db {
                out.gain_margin_db = gm;
                out.phase_crossover_rad_s = Some(omega);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lti::Tf;

    fn delay(w: f64, t: f64) -> Complex<f64> {
        Complex::new(0.0, -w * t).exp()
    }

    /// K·e^{−sT}/s: ω_gc = K, PM = 90° − K·T·180°/π; ω_pc = π/(2T), GM = 20·log10(π/(2KT)).
    fn check_integrator_delay(m: &Margins, k: f64, t: f64) {
        assert!((m.gain_crossover_rad_s.unwrap() - k).abs() < 1e-10 * k, "{m:?}");
        assert!(
            (m.phase_margin_deg - (90.0 - (k * t).to_degrees())).abs() < 1e-8,
            "{m:?}"
        );
        assert!(
            (m.phase_crossover_rad_s.unwrap() - PI / (2.0 * t)).abs() < 1e-10 / t,
            "{m:?}"
        );
        assert!(
            (m.gain_margin_db - 20.0 * (PI / (2.0 * k * t)).log10()).abs() < 1e-8,
            "{m:?}"
        );
    }

    #[test]
    fn integrator_plus_delay_matches_the_closed_form() {
        for (k, t) in [(1.0, 0.1), (5.0, 0.02), (0.3, 1.5)] {
            let m = margins(|w| k * delay(w, t) / Complex::new(0.0, w), 1e-3, 1e4).unwrap();
            check_integrator_delay(&m, k, t);
        }
        // Unstable (K·T > π/2): both margins negative, same closed forms.
        let (k, t) = (20.0, 0.1);
        let m = margins(|w| k * delay(w, t) / Complex::new(0.0, w), 1e-2, 1e3).unwrap();
        check_integrator_delay(&m, k, t);
        assert!(m.phase_margin_deg < 0.0 && m.gain_margin_db < 0.0);
    }

    #[test]
    fn first_order_plus_dead_time_with_a_cancelling_pi_is_an_integrator_plus_delay() {
        // (kp + ki/s)·K·e^{−sL}/(τs + 1) with ki/kp = 1/τ = kp·K/τ·e^{−sL}/s.
        let (k, tau, l, kp) = (2.0, 0.4, 0.05, 1.5);
        let open = Tf::pi(kp, kp / tau)
            .unwrap()
            .series(&Tf::first_order(k, tau).unwrap())
            .unwrap();
        let m = margins(|w| open.freq(w) * delay(w, l), 1e-2, 1e4).unwrap();
        check_integrator_delay(&m, kp * k / tau, l);
    }

    #[test]
    fn first_order_plus_dead_time_with_a_gain_matches_the_closed_form() {
        // K·e^{−sL}/(τs + 1): |L| = 1 at ω_gc = √(K² − 1)/τ, PM = 180° − atan(ω_gc·τ) − ω_gc·L;
        // the phase crossover solves atan(ωτ) + ωL = π (Newton here), GM = 20·log10(√(1 + ω²τ²)/K).
        let (k, tau, l) = (4.0, 1.0, 0.2);
        let m = margins(|w| k * delay(w, l) / Complex::new(1.0, w * tau), 1e-3, 1e3).unwrap();
        let wgc = (k * k - 1.0).sqrt() / tau;
        assert!((m.gain_crossover_rad_s.unwrap() - wgc).abs() < 1e-10);
        assert!(
            (m.phase_margin_deg - (180.0 - (wgc * tau).atan().to_degrees() - (wgc * l).to_degrees())).abs()
                < 1e-8
        );
        let mut w = 5.0;
        for _ in 0..50 {
            w -= ((w * tau).atan() + w * l - PI) / (tau / (1.0 + w * w * tau * tau) + l);
        }
        assert!((m.phase_crossover_rad_s.unwrap() - w).abs() < 1e-9 * w);
        assert!((m.gain_margin_db - 20.0 * ((1.0 + w * w * tau * tau).sqrt() / k).log10()).abs() < 1e-8);
    }

    #[test]
    fn the_minimum_is_taken_over_all_phase_crossings_minus_540_included() {
        // L = R(ω)·e^{−jωT}, R real and positive with a bump at 3π/T: the phase crosses −180° at π/T
        // and −540° at 3π/T, where |L| is larger, so the gain margin is −20·log10 R(3π/T).
        // R < 1 everywhere: no gain crossing.
        let t = 0.01;
        let r = |w: f64| 0.3 + 0.5 * (-((w - 3.0 * PI / t) / (0.3 * PI / t)).powi(2)).exp();
        let m = margins(|w| r(w) * delay(w, t), 1.0, 1e4).unwrap();
        assert!(
            (m.phase_crossover_rad_s.unwrap() - 3.0 * PI / t).abs() < 1e-9 / t,
            "{m:?}"
        );
        assert!((m.gain_margin_db + 20.0 * r(3.0 * PI / t).log10()).abs() < 1e-10);
        assert_eq!(
            (m.phase_margin_deg, m.gain_crossover_rad_s),
            (f64::INFINITY, None)
        );
        // Without the bump the first crossing is the minimum.
        let m = margins(|w| 0.3 * delay(w, t), 1.0, 1e4).unwrap();
        assert!((m.phase_crossover_rad_s.unwrap() - PI / t).abs() < 1e-9 / t);
        assert!((m.gain_margin_db + 20.0 * 0.3f64.log10()).abs() < 1e-10);
    }

    #[test]
    fn the_minimum_is_taken_over_all_gain_crossings() {
        // |L| = 1 at ω = 1 and 100 (phase −90° − ω·T): the second crossing has the lower margin.
        // L = R(ω)·(−j)·e^{−jωT} with R = 2 between the crossings: R(ω) = 2^{bump}, real.
        let t = 1e-3;
        let r = |w: f64| {
            if (1.0..=100.0).contains(&w) {
                2f64.powf(((w.ln() / 100f64.ln()) * PI).sin())
            } else {
                0.5
            }
        };
        let m = margins(|w| r(w) * Complex::new(0.0, -1.0) * delay(w, t), 1e-2, 1e3).unwrap();
        assert!((m.gain_crossover_rad_s.unwrap() - 100.0).abs() < 1e-8, "{m:?}");
        assert!((m.phase_margin_deg - (90.0 - (100.0 * t).to_degrees())).abs() < 1e-7);
    }

    #[test]
    fn a_phase_that_never_crosses_gives_an_infinite_gain_margin() {
        // K/(s + 1), K = 3: phase in (−90°, 0]; ω_gc = √(K² − 1), PM = 180° − atan(ω_gc).
        let m = margins(|w| 3.0 / Complex::new(1.0, w), 1e-3, 1e3).unwrap();
        assert_eq!((m.gain_margin_db, m.phase_crossover_rad_s), (f64::INFINITY, None));
        assert!((m.gain_crossover_rad_s.unwrap() - 8f64.sqrt()).abs() < 1e-10);
        assert!((m.phase_margin_deg - (180.0 - 8f64.sqrt().atan().to_degrees())).abs() < 1e-8);
    }

    #[test]
    fn a_peak_between_scan_points_is_found_when_its_frequency_is_included() {
        // L = −j·R(ω), R = 0.5 + 1.5·exp(−((ω − ω_r)/w)²) with w = 5·10⁻⁴·ω_r, ω_r midway between two
        // scan points: the phase (−90°) and |L| at the points do not move, so nothing is refined.
        // (A lightly damped pole pair is found without help: its phase swings by 180°; a pole pair
        // next to a zero pair is not.) R = 1 at ω_r ± w·√ln 3, PM = 90°.
        let wr = 10f64.powf(0.505);
        let w = 5e-4 * wr;
        let l = |x: f64| Complex::new(0.0, -(0.5 + 1.5 * (-((x - wr) / w).powi(2)).exp()));
        let missed = margins(l, 1.0, 100.0).unwrap();
        assert_eq!(
            (missed.phase_margin_deg, missed.gain_crossover_rad_s),
            (f64::INFINITY, None)
        );
        let m = margins_including(l, 1.0, 100.0, &[wr, 0.5, f64::MAX]).unwrap();
        assert!(
            (m.gain_crossover_rad_s.unwrap() - (wr - w * 3f64.ln().sqrt())).abs() < 1e-12 * wr,
            "{m:?}"
        );
        assert!((m.phase_margin_deg - 90.0).abs() < 1e-12, "{m:?}");
        assert!(matches!(
            margins_including(l, 1.0, 100.0, &[f64::NAN]),
            Err(LtiError::InvalidArgument {
                name: "include_rad_s",
                ..
            })
        ));
        // A lightly damped resonance k·ω_r²/(s² + 2ζω_r s + ω_r²) at the same place is found by the
        // phase refinement alone: with u = (ω/ω_r)², |L| = 1 at u = 1 − 2ζ² ± √((1 − 2ζ²)² − 1 + k²),
        // phase −atan2(2ζ√u, 1 − u); the upper crossing has the smaller margin.
        let (z, k) = (1e-3, 3e-3);
        let res = |x: f64| {
            let s = Complex::new(0.0, x);
            k * wr * wr / (s * s + 2.0 * z * wr * s + wr * wr)
        };
        let m = margins(res, 1.0, 100.0).unwrap();
        let b = 1.0 - 2.0 * z * z;
        let u = b + (b * b - 1.0 + k * k).sqrt();
        let pm = 180.0 - (2.0 * z * u.sqrt()).atan2(1.0 - u).to_degrees();
        assert!(
            (m.gain_crossover_rad_s.unwrap() - wr * u.sqrt()).abs() < 1e-9 * wr,
            "{m:?}"
        );
        assert!((m.phase_margin_deg - pm).abs() < 1e-6, "{m:?} vs {pm}");
    }

    #[test]
    fn bad_ranges_and_non_finite_responses_are_errors() {
        let l = |w: f64| Complex::new(1.0 / w, 0.0);
        assert!(matches!(
            margins(l, 0.0, 1.0),
            Err(LtiError::InvalidArgument {
                name: "omega_min_rad_s",
                ..
            })
        ));
        assert!(matches!(
            margins(l, 1.0, 1.0),
            Err(LtiError::InvalidArgument {
                name: "omega_max_rad_s",
                ..
            })
        ));
        assert!(matches!(
            margins(l, 1.0, f64::INFINITY),
            Err(LtiError::InvalidArgument { .. })
        ));
        let e = margins(
            |w| {
                if w > 10.0 {
                    Complex::new(f64::NAN, 0.0)
                } else {
                    l(w)
                }
            },
            1.0,
            100.0,
        )
        .unwrap_err();
        assert!(matches!(e, LtiError::NonFiniteResponse { omega_rad_s, .. } if omega_rad_s > 10.0));
    }
}
