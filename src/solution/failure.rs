//! A failed solve by element id: the typed [`SolveError`] of a stop reason, and the
//! [`SolveFailure`] that keeps the last iterate, the mismatch history and the worst equation.

use serde::Serialize;

use crate::equations::{Equation, Unknown};
use crate::error::SolveError;
use crate::model::ids::Converter;
use crate::model::{DcdcMode, Grid, Limit, PfcMode};
use crate::network::PuPfcControl;
use crate::solve::{Divergence, Outcome, Problem, StopReason, Stopped, Termination};

/// A bus voltage of the last iterate of a failed solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BusIterate {
    /// Bus id.
    pub id: String,
    /// Voltage, pu.
    pub v_pu: f64,
}

/// A PFC ratio of the last iterate of a failed solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PfcIterate {
    /// PFC id.
    pub id: String,
    /// Ratio `n_H`.
    pub n_h: f64,
}

/// What a failed solve leaves behind, by element id: the error, the last iterate, the mismatch
/// history and the equation that was worst.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolveFailure {
    /// The typed error.
    #[serde(skip)]
    pub error: SolveError,
    /// Its message.
    pub message: String,
    /// Newton iterations performed.
    pub iterations: usize,
    /// Largest mismatch at each iterate, pu, starting with the initial guess.
    pub mismatch_history_pu: Vec<f64>,
    /// The equation with the largest mismatch at the last iterate, e.g. `power balance at bus
    /// "Bb-B4"` or `power target of pfc "SPDC-1"`.
    pub worst_equation: Option<String>,
    /// Bus voltages at the last iterate.
    pub last_iterate_buses: Vec<BusIterate>,
    /// PFC ratios at the last iterate.
    pub last_iterate_pfcs: Vec<PfcIterate>,
}

impl SolveFailure {
    /// The failure of `out`, an outcome of `problem` (built from `grid`), with `error`.
    pub fn new(grid: &Grid, problem: &Problem, out: &Outcome, error: SolveError) -> SolveFailure {
        let worst_equation = out.worst_row.and_then(|r| describe_equation(grid, problem, r));
        // Where the iteration stalled, and what to try.
        let hint = match (&error, &worst_equation) {
            (SolveError::NotConverged { .. }, Some(w)) => {
                format!("; it stalled at the {w}: raise max_iterations, or check the set-points there")
            }
            (SolveError::Diverged { .. }, Some(w)) => format!(
                "; it stalled at the {w}: the case may have no solution near its set-points (check the set-points and limits there)"
            ),
            _ => String::new(),
        };
        SolveFailure {
            message: format!("{error}{hint}"),
            error,
            iterations: out.iterations,
            mismatch_history_pu: out.mismatch_history.clone(),
            worst_equation,
            last_iterate_buses: grid
                .buses()
                .iter()
                .zip(&out.v_pu)
                .map(|(b, &v_pu)| BusIterate {
                    id: b.id.clone(),
                    v_pu,
                })
                .collect(),
            last_iterate_pfcs: grid
                .pfcs()
                .iter()
                .zip(&out.n_h)
                .map(|(p, &n_h)| PfcIterate {
                    id: p.id.clone(),
                    n_h,
                })
                .collect(),
        }
    }

    /// The failure of a stopped limit driver on `base` (built from `grid`).
    pub fn of_stop(grid: &Grid, base: &Problem, stopped: &Stopped) -> SolveFailure {
        let problem = stopped.problem(base);
        let error = stop_error(grid, problem, stopped);
        SolveFailure::new(grid, problem, &stopped.outcome, error)
    }
}

/// Describes an equation (Jacobian row) by element id.
pub fn describe_equation(grid: &Grid, problem: &Problem, row: usize) -> Option<String> {
    let layout = problem.layout();
    Some(match layout.equations.get(row)? {
        Equation::Balance(g) => {
            let members = layout.members(*g);
            let ids: Vec<&str> = members.iter().map(|b| grid.bus(*b).id.as_str()).collect();
            if ids.len() == 1 {
                format!("power balance at bus \"{}\"", ids[0])
            } else {
                format!("power balance of the PFC-tied buses [{}]", ids.join(", "))
            }
        }
        Equation::Control(p) => format!("power target of pfc \"{}\"", grid.pfc(*p).id),
        Equation::Throughput(d) => format!("power set-point of dcdc \"{}\"", grid.dcdc(*d).id),
        Equation::Rating(p) => format!("converter rating of pfc \"{}\"", grid.pfc(*p).id),
    })
}

/// Describes a Jacobian column by element id.
pub fn describe_unknown(grid: &Grid, problem: &Problem, column: usize) -> String {
    match problem.layout().unknowns.get(column) {
        Some(Unknown::Voltage(b)) => format!("voltage of bus \"{}\"", grid.bus(*b).id),
        Some(Unknown::Ratio(Converter::Pfc(p))) => format!("n_h of pfc \"{}\"", grid.pfc(*p).id),
        Some(Unknown::Ratio(Converter::Dcdc(d))) => format!("ratio of dcdc \"{}\"", grid.dcdc(*d).id),
        None => format!("column {column}"),
    }
}

/// The error of a stopped limit driver, naming elements by id.
pub fn stop_error(grid: &Grid, problem: &Problem, stopped: &Stopped) -> SolveError {
    let out = &stopped.outcome;
    match &stopped.reason {
        StopReason::RatingExceeded { pfc, converter_pu } => SolveError::RatingExceeded {
            pfc: grid.pfc(*pfc).id.clone(),
            converter_mw: problem.network().bases.p_to_mw(*converter_pu),
            rating_mw: grid.pfc(*pfc).rating_mw.unwrap_or(f64::NAN),
        },
        StopReason::OutOfReach {
            converter,
            limit,
            reachable,
        } => {
            let mut error = match out.termination {
                // A converged state whose converter breaks a limit, or a run that failed at a
                // target beyond every state its limits allow: reported at that converter.
                Termination::Converged | Termination::Diverged { .. } | Termination::MaxIterations => {
                    out_of_reach(grid, problem, out, *converter)
                }
                _ => solve_error(grid, problem, out),
            }
            .unwrap_or(SolveError::NotConverged {
                iterations: out.iterations,
                max_mismatch_pu: out.max_mismatch_pu(),
            });
            if let (
                SolveError::TargetOutOfReach {
                    reachable: r,
                    limit: l,
                    bound,
                    ..
                },
                Converter::Pfc(p),
            ) = (&mut error, converter)
            {
                *r = *reachable;
                *l = *limit;
                let pfc = grid.pfc(*p);
                *bound = match limit {
                    Limit::NhMin => pfc.n_h_lower(),
                    Limit::Rating => pfc.rating_mw.unwrap_or(f64::NAN),
                    _ => pfc.n_h_max,
                };
            }
            error
        }
        StopReason::BeyondLoadability { fraction, bus, v_pu } => {
            let newton = solve_error(grid, problem, out).unwrap_or(SolveError::NotConverged {
                iterations: out.iterations,
                max_mismatch_pu: out.max_mismatch_pu(),
            });
            SolveError::BeyondLoadability {
                percent: (fraction * 1000.0).floor() / 10.0,
                bus: grid.bus(*bus).id.clone(),
                v_pu: (v_pu * 1e4).round() / 1e4,
                iterations: out.iterations,
                max_mismatch_pu: out.max_mismatch_pu(),
                newton: newton.to_string(),
            }
        }
        StopReason::CannotHold { converter } => {
            let num = crate::error::num;
            let (element, limits) = match *converter {
                Converter::Pfc(p) => {
                    let pfc = grid.pfc(p);
                    let mut l = format!(
                        "n_h_min = {}, n_h_max = {}",
                        num(pfc.n_h_lower()),
                        num(pfc.n_h_max)
                    );
                    if let Some(r) = pfc.rating_mw {
                        l.push_str(&format!(", rating_mw = {}", num(r)));
                    }
                    (format!("pfc \"{}\"", crate::error::esc(&pfc.id)), l)
                }
                Converter::Dcdc(d) => {
                    let dc = grid.dcdc(d);
                    let opt = |x: Option<f64>| x.map_or("none".to_string(), num);
                    (
                        format!("dcdc \"{}\"", crate::error::esc(&dc.id)),
                        format!(
                            "ratio_min = {}, ratio_max = {}",
                            opt(dc.ratio_min),
                            opt(dc.ratio_max)
                        ),
                    )
                }
            };
            SolveError::CannotHold { element, limits }
        }
        _ => solve_error(grid, problem, out).unwrap_or(SolveError::NotConverged {
            iterations: out.iterations,
            max_mismatch_pu: out.max_mismatch_pu(),
        }),
    }
}

/// Turns a failed outcome of `problem` into a [`SolveError`] naming elements by id; `None` when it
/// converged.
pub fn solve_error(grid: &Grid, problem: &Problem, out: &Outcome) -> Option<SolveError> {
    let net = problem.network();
    let max_mismatch_pu = out.max_mismatch_pu();
    Some(match &out.termination {
        Termination::Converged => return None,
        Termination::MaxIterations => SolveError::NotConverged {
            iterations: out.iterations,
            max_mismatch_pu,
        },
        Termination::Diverged { reason } => {
            // The mismatch before the failing step: the last finite one.
            let max_mismatch_pu = out
                .mismatch_history
                .iter()
                .rev()
                .copied()
                .find(|m| m.is_finite())
                .unwrap_or(max_mismatch_pu);
            let reason = match *reason {
                Divergence::NonFiniteMismatch => "the mismatch is not finite".to_string(),
                Divergence::Voltage { bus, value } => {
                    format!("voltage of bus \"{}\" became {value:e}", grid.bus(bus).id)
                }
                Divergence::Ratio {
                    converter: Converter::Pfc(p),
                    value,
                } => format!(
                    "n_h of pfc \"{}\" became {value:e} (1 + n_h must be positive)",
                    grid.pfc(p).id
                ),
                // A DC/DC converter's unknown is 1 + n = ratio · V_base,in / V_base,out.
                Divergence::Ratio {
                    converter: Converter::Dcdc(d),
                    value,
                } => format!(
                    "the ratio of dcdc \"{}\" left the positive numbers (1 + n = {:e})",
                    grid.dcdc(d).id,
                    1.0 + value
                ),
                Divergence::NoDescent => {
                    "no step along the Newton direction (down to 1/4096 of it) reduces the mismatch"
                        .to_string()
                }
            };
            SolveError::Diverged {
                iteration: out.iterations,
                max_mismatch_pu,
                reason,
            }
        }
        Termination::SingularJacobian { column } => SolveError::SingularJacobian {
            iteration: out.iterations,
            unknown: describe_unknown(grid, problem, *column),
            max_mismatch_pu,
        },
        Termination::IllConditioned { line, floor_pu, .. } => {
            let (element, r_pu) = match line {
                Some(l) => (
                    format!("line \"{}\"", grid.line(*l).id),
                    1.0 / net.lines[l.0].g_series_pu,
                ),
                None => ("an equation".to_string(), f64::NAN),
            };
            SolveError::IllConditioned {
                iterations: out.iterations,
                element,
                r_pu,
                floor_pu: *floor_pu,
                max_mismatch_pu,
            }
        }
        Termination::TargetOutOfReach { converter } => return out_of_reach(grid, problem, out, *converter),
        // Terminations added later name no element yet.
        #[allow(unreachable_patterns)]
        _ => SolveError::NotConverged {
            iterations: out.iterations,
            max_mismatch_pu,
        },
    })
}

/// The out-of-reach error of converter `c` at `out`, naming it by id.
fn out_of_reach(grid: &Grid, problem: &Problem, out: &Outcome, c: Converter) -> Option<SolveError> {
    let net = problem.network();
    Some(match &c {
        Converter::Dcdc(d) => {
            let dc = grid.dcdc(*d);
            let pd = &net.dcdcs[d.0];
            let k = net.v_base_kv[pd.output.0] / net.v_base_kv[pd.input.0];
            SolveError::DcdcOutOfReach {
                iterations: out.iterations,
                dcdc: dc.id.clone(),
                p_mw: match (dc.mode, pd.control) {
                    (_, crate::network::PuDcdcControl::Power { p_set_mw, .. }) => p_set_mw,
                    (DcdcMode::Power { p_mw }, _) => p_mw,
                    (DcdcMode::Fixed, _) => f64::NAN,
                },
                ratio: (1.0 + out.dcdc_n[d.0]) * k,
                ratio_min: dc.ratio_min,
                ratio_max: dc.ratio_max,
            }
        }
        Converter::Pfc(pk) => {
            let p = grid.pfc(*pk);
            let n = out.n_h[pk.0];
            SolveError::TargetOutOfReach {
                iterations: out.iterations,
                pfc: p.id.as_str().into(),
                line: p
                    .control
                    .as_ref()
                    .map(|c| c.line.as_str())
                    .unwrap_or_default()
                    .into(),
                target_pu: match (p.mode, &net.pfcs[pk.0].control) {
                    (_, PuPfcControl::Power { target_pu, .. }) => *target_pu,
                    (PfcMode::Power { p_target_mw }, _) => grid.bases().p_to_pu(p_target_mw),
                    (_, PuPfcControl::Current { target_pu, .. }) => *target_pu,
                    _ => f64::NAN,
                },
                n_h: n,
                limit: if n < p.n_h_lower() {
                    Limit::NhMin
                } else {
                    Limit::NhMax
                },
                bound: if n < p.n_h_lower() {
                    p.n_h_lower()
                } else {
                    p.n_h_max
                },
                current_ka_per_pu: match net.pfcs[pk.0].control {
                    PuPfcControl::Current { line, .. } => Some(net.current_pu_to_ka(line, 1.0)),
                    _ => None,
                },
                reachable: None,
            }
        }
    })
}
