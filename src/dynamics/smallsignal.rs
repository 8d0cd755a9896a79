//! Small-signal analysis of the averaged model at the power flow (the paper's Section II-C):
//!
//! - the linearisation `A = ∂f/∂x` (exact, forward-mode dual numbers), checked against central
//!   finite differences;
//! - its modes ([`crate::lti::modes`]): eigenvalue, frequency, damping ratio and the states that
//!   take part most;
//! - for each PFC in power-flow control, the open-loop frequency response of its power loop,
//!   opened at the PI: `L(jω) = −(k_p + k_i/jω) · G(jω)` with `G = C (jωI − A_o)⁻¹ B` the response
//!   of the loop error `e = P_m − P_ref` to the compensation voltage `ΔV` with the PI removed (the
//!   grid, the droop, the reference filter, the measurement filter and the Padé delay included;
//!   the minus sign because `G(0) < 0`: a higher series voltage lowers the line's power), and its
//!   gain and phase margins ([`crate::lti::margins`], the smallest over all crossings);
//! - the mode of the PFC's input node (most participation of its voltage) and its damping for a
//!   range of measurement filters;
//! - optionally a PI tuning ([`crate::lti::tune_pi`]) for a settling time and overshoot on the
//!   reduced plant `K·Padé₂(T)/((τ_f s + 1)(τ_r s + 1))`, `K = −G(0)`, `τ_r` the reference filter's
//!   (the controlled line's L/R), with the full loop's margins at the tuned gains.

use nalgebra::{DMatrix, DVector};

use crate::dynamics::dual::Dual;
use crate::dynamics::model::{AveragedModel, PortKind};
use crate::dynamics::DynamicsError;
use crate::lti::{margins_including, modes, tune_pi, Margins, Mode, PiTuning, StateSpace, Tf};
use crate::model::Grid;
use crate::solve::SolveOptions;

/// One mode, with the states that take part most.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeReport {
    /// Real part of the eigenvalue, 1/s.
    pub real_per_s: f64,
    /// Imaginary part, rad/s (≥ 0: one of each conjugate pair is reported).
    pub imag_rad_s: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// The (up to) three states of largest participation, with their participation factors.
    pub dominant: Vec<(String, f64)>,
}

/// The power loop of one PFC.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopReport {
    /// PFC id.
    pub pfc: String,
    /// Its PI gains (pu voltage per pu power; per s).
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
    /// `−G(0)`: the static gain of the line's power to the compensation voltage, pu/pu.
    pub plant_dc_gain: f64,
    /// The margins at these gains.
    pub margins: Margins,
    /// The mode of the PFC's input node (largest participation of its voltage).
    pub input_node_mode: Option<ModeReport>,
    /// The gains of [`LoopReport::filter_sweep`]: the tuned ones (the sweep is made only when a
    /// tuning is asked for).
    pub sweep_gains: (f64, f64),
    /// The loop at [`LoopReport::sweep_gains`] for each measurement filter of [`FILTERS_S`].
    pub filter_sweep: Vec<FilterPoint>,
    /// A PI tuning for the requested settling time and overshoot, with the full loop's margins.
    pub tuning: Option<(PiTuning, Margins)>,
}

/// The loop with one measurement filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterPoint {
    /// The filter's time constant, s.
    pub tau_filter_s: f64,
    /// The damping ratio of the input node's mode.
    pub node_damping_ratio: f64,
    /// The least damping ratio of all modes (negative: unstable).
    pub least_damping_ratio: f64,
    /// The loop's margins.
    pub margins: Margins,
}

/// The analysis of one case.
#[derive(Debug, Clone, PartialEq)]
pub struct SmallSignal {
    /// State names, in the order of the matrix.
    pub states: Vec<String>,
    /// Modes, least damped first.
    pub modes: Vec<ModeReport>,
    /// Each PFC in power-flow control.
    pub loops: Vec<LoopReport>,
    /// Largest relative difference of the analytic Jacobian to central finite differences.
    pub jacobian_fd_difference: f64,
}

/// The frequency range of the margin scan, rad/s.
pub const OMEGA_RANGE_RAD_S: (f64, f64) = (1e-2, 1e5);

/// The measurement filters of [`LoopReport::filter_sweep`], s.
pub const FILTERS_S: [f64; 8] = [1e-5, 2.5e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2];

fn lti_err(e: crate::lti::LtiError) -> DynamicsError {
    DynamicsError::Integration {
        t_s: 0.0,
        message: format!("small-signal analysis: {e}"),
    }
}

/// Analyses `grid` at its power flow; `tune = Some((settling_s, overshoot))` also tunes each
/// PFC's PI.
///
/// ```
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
/// let ss = hvdcflow::dynamics::smallsignal::analyse(&grid, &hvdcflow::SolveOptions::default(), None)?;
/// assert!(ss.modes.iter().all(|m| m.real_per_s < 0.0)); // stable at the power flow
/// assert!(ss.loops[0].margins.phase_margin_deg > 30.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn analyse(
    grid: &Grid,
    options: &SolveOptions,
    tune: Option<(f64, f64)>,
) -> Result<SmallSignal, DynamicsError> {
    let flows = crate::dynamics::simulate::flows_at(grid, options, &[], 0.0)?;
    let model = AveragedModel::new(grid, &flows)?;
    let x0 = model.initial_state().to_vec();
    let a = model.jacobian(0.0, &x0);
    let jacobian_fd_difference = jacobian_fd_difference(&model, &x0);
    let names = model.state_names().to_vec();
    let all = modes(&a).map_err(lti_err)?;
    let reports: Vec<ModeReport> = all
        .iter()
        .filter(|m| m.eigenvalue.im >= 0.0)
        .map(|m| report(m, &names))
        .collect();
    let mut loops = Vec::new();
    for (p, port) in model.ports.iter().enumerate() {
        let PortKind::Pfc(c) = &port.kind else { continue };
        if !c.active {
            continue;
        }
        let id = grid.pfc(c.pfc).id.clone();
        let plant = open_loop_plant(&model, p, &x0)?;
        let plant_dc_gain = -plant.dc_gain();
        let (kp, ki) = (c.kp, c.ki);
        let m = loop_margins(&plant, kp, ki)?;
        // The input node's mode, and the loop against the measurement filter.
        let input_state = names
            .iter()
            .position(|n| *n == format!("{}.v_pu", grid.bus(port.input).id));
        let node_mode = |ms: &[Mode]| -> Option<Mode> {
            let k = input_state?;
            ms.iter()
                .filter(|m| m.eigenvalue.im > 0.0)
                .max_by(|x, y| x.participation[k].total_cmp(&y.participation[k]))
                .cloned()
        };
        let input_node_mode = node_mode(&all).map(|m| report(&m, &names));
        let tuning = match tune {
            None => None,
            Some((settling_s, overshoot)) => {
                let reduced = Tf::gain(plant_dc_gain)
                    .and_then(|g| g.series(&Tf::first_order(1.0, c.tau_f)?))
                    .and_then(|g| g.series(&Tf::first_order(1.0, c.tau_ref)?))
                    .and_then(|g| {
                        if c.t_delay > 0.0 {
                            g.series(&Tf::pade2(c.t_delay)?)
                        } else {
                            Ok(g)
                        }
                    })
                    .map_err(lti_err)?;
                let t = tune_pi(&reduced, settling_s, overshoot).map_err(lti_err)?;
                let m = loop_margins(&plant, t.kp, t.ki)?;
                Some((t, m))
            }
        };
        let sweep_gains = tuning.as_ref().map_or((kp, ki), |(t, _)| (t.kp, t.ki));
        let mut filter_sweep = Vec::new();
        // The sweep tells something only where the loop reaches the node's frequency: with the
        // tuned gains (the case's integral-only default leaves the node mode untouched).
        let taus: &[f64] = if tuning.is_some() { &FILTERS_S } else { &[] };
        for &tau in taus {
            let mut m2 = model.clone();
            if let PortKind::Pfc(c2) = &mut m2.ports[p].kind {
                c2.tau_f = tau;
                (c2.kp, c2.ki) = sweep_gains;
            }
            let ms = modes(&m2.jacobian(0.0, &x0)).map_err(lti_err)?;
            let least = ms.iter().map(|m| m.damping_ratio).fold(f64::INFINITY, f64::min);
            let node = node_mode(&ms).map_or(f64::NAN, |m| m.damping_ratio);
            let plant2 = open_loop_plant(&m2, p, &x0)?;
            filter_sweep.push(FilterPoint {
                tau_filter_s: tau,
                node_damping_ratio: node,
                least_damping_ratio: least,
                margins: loop_margins(&plant2, sweep_gains.0, sweep_gains.1)?,
            });
        }
        loops.push(LoopReport {
            pfc: id,
            kp,
            ki,
            plant_dc_gain,
            margins: m,
            input_node_mode,
            sweep_gains,
            filter_sweep,
            tuning,
        });
    }
    Ok(SmallSignal {
        states: names,
        modes: reports,
        loops,
        jacobian_fd_difference,
    })
}

/// The margins of `L = −(kp + ki/s)·G`, the scan refined at the plant's modes (|λ|), so that a
/// lightly damped resonance is not stepped over.
fn loop_margins(plant: &StateSpace, kp: f64, ki: f64) -> Result<Margins, DynamicsError> {
    let at: Vec<f64> = plant
        .poles()
        .map_err(lti_err)?
        .iter()
        .map(|p| p.norm())
        .filter(|w| *w > OMEGA_RANGE_RAD_S.0 && *w < OMEGA_RANGE_RAD_S.1)
        .collect();
    margins_including(
        |w| {
            let s = nalgebra::Complex::new(0.0, w);
            -(nalgebra::Complex::new(kp, 0.0) + nalgebra::Complex::new(ki, 0.0) / s) * plant.freq(w)
        },
        OMEGA_RANGE_RAD_S.0,
        OMEGA_RANGE_RAD_S.1,
        &at,
    )
    .map_err(lti_err)
}

/// The open-loop plant `G(s)` of PFC port `p`: the model with its PI output replaced by the
/// integrator state held as an input (`ΔV = x_i`, `dx_i/dt = 0`), linearised; `B` is the `x_i`
/// column, `C` the gradient of the loop error, both without the `x_i` row and column.
fn open_loop_plant(model: &AveragedModel, p: usize, x0: &[f64]) -> Result<StateSpace, DynamicsError> {
    let mut open = model.clone();
    let PortKind::Pfc(c) = &mut open.ports[p].kind else {
        return Err(DynamicsError::Unsupported {
            element: format!("two-port #{p}"),
            reason: "is a DC/DC converter: it has no power loop".into(),
        });
    };
    c.open = Some(0.0);
    let xi = c.xi;
    let j = open.jacobian(0.0, x0);
    let n = x0.len();
    let keep: Vec<usize> = (0..n).filter(|&k| k != xi).collect();
    let a = DMatrix::from_fn(keep.len(), keep.len(), |r, c| j[(keep[r], keep[c])]);
    let b = DVector::from_iterator(keep.len(), keep.iter().map(|&r| j[(r, xi)]));
    // C: ∂e/∂x by dual numbers, one seed per state.
    let mut c = DVector::zeros(keep.len());
    for (ci, &k) in keep.iter().enumerate() {
        let xd: Vec<Dual> = x0
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual {
                v,
                d: if i == k { 1.0 } else { 0.0 },
            })
            .collect();
        c[ci] = open.pfc_error(&xd, p).d;
    }
    StateSpace::new(a, b, c, 0.0).map_err(lti_err)
}

fn report(m: &Mode, names: &[String]) -> ModeReport {
    let mut idx: Vec<usize> = (0..m.participation.len()).collect();
    idx.sort_by(|a, b| m.participation[*b].total_cmp(&m.participation[*a]));
    ModeReport {
        real_per_s: m.eigenvalue.re,
        imag_rad_s: m.eigenvalue.im.abs(),
        frequency_hz: m.frequency_hz,
        damping_ratio: m.damping_ratio,
        dominant: idx
            .iter()
            .take(3)
            .map(|&k| (names[k].clone(), m.participation[k]))
            .collect(),
    }
}

/// The largest difference of the model's analytic Jacobian at `x` to central differences of its
/// right-hand side (step `1e-6·max(|x_k|, 1e-3)`), relative to the largest entry of each row.
pub fn jacobian_fd_difference(model: &AveragedModel, x: &[f64]) -> f64 {
    let a = model.jacobian(0.0, x);
    let n = x.len();
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut worst = 0.0f64;
    for k in 0..n {
        let h = 1e-6 * x[k].abs().max(1e-3);
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[k] += h;
        xm[k] -= h;
        model.derivative(0.0, &xp, &mut fp);
        model.derivative(0.0, &xm, &mut fm);
        for r in 0..n {
            let fd = (fp[r] - fm[r]) / (2.0 * h);
            // Relative to the row's largest entry: central differences carry a round-off of
            // about eps·|f|/h, and |f| scales with the row.
            let scale = (0..n).map(|c| a[(r, c)].abs()).fold(1.0, f64::max);
            worst = worst.max((fd - a[(r, k)]).abs() / scale);
        }
    }
    worst
}
