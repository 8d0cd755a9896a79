//! The limit driver: Newton–Raphson ([`Problem::solve_in`]) inside a loop that holds converters at
//! their binding limits, as MATPOWER's `runpf` holds generator limits around `newtonpf`. Every
//! command solves through [`solve_limited`]: `solve`, the studies and the time series alike.
//!
//! - A converter whose ratio must leave its range (PFC `n_h_min`/`n_h_max`, DC/DC
//!   `ratio_min`/`ratio_max`) ends the Newton run with [`Termination::TargetOutOfReach`]; the
//!   driver holds it at the limit it left by (a known ratio, [`crate::network::PuPfc::held`]) and
//!   solves again from the flat start.
//! - A PFC whose converter handles more than its rating (`|ΔV·I|`, eq. 3) is held at the ratio
//!   that gives its rating (converter power is about proportional to `n_H`), refined over a few
//!   solves.
//! - With [`SolveOptions::strict_limits`] either is a failure instead, that says what is reachable.
//!
//! The held state is reported with `target_met = false` and the limit (`at_limit`).

use crate::equations::laws::converter_power;
use crate::equations::Injections;
use crate::model::ids::{Converter, PfcIx};
use crate::model::Limit;
use crate::network::{Network, Tying};
use crate::solve::newton::Workspace;
use crate::solve::options::SolveOptions;
use crate::solve::outcome::{Outcome, Termination};
use crate::solve::problem::Problem;

/// Where a solve starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start<'a> {
    /// The documented start ([`Problem::initial_guess`]).
    Flat,
    /// A previous solution of the same problem (a warm start); a warm solve that fails is retried
    /// once from the flat start.
    Warm(&'a [f64]),
}

/// A converged solve, with the converters the driver held at limits.
#[derive(Debug, Clone)]
pub struct Limited {
    /// The problem solved when a limit binds: the case's with those converters held (`None`: the
    /// case's own problem, nothing held).
    pub held: Option<Problem>,
    /// The outcome of the last Newton run (converged).
    pub outcome: Outcome,
}

impl Limited {
    /// The problem whose state [`Limited::outcome`] is: the held one, or `base`.
    pub fn problem<'a>(&'a self, base: &'a Problem) -> &'a Problem {
        self.held.as_ref().unwrap_or(base)
    }
}

/// Why the driver stopped without a solution.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum StopReason {
    /// The Newton run stopped: [`Outcome::termination`] says why.
    Newton,
    /// A converter's target is beyond its ratio limits and the limits are strict (or holding it
    /// did not settle): what the controlled line carries with the PFC held at the limit, when
    /// that solves (`(n, pu)`).
    OutOfReach {
        /// The converter.
        converter: Converter,
        /// The limit it leaves its range by.
        limit: Limit,
        /// The ratio at that limit and what the controlled line carries there, pu.
        reachable: Option<(f64, f64)>,
    },
    /// A PFC's converter would handle more than its rating and the limits are strict.
    RatingExceeded {
        /// The PFC.
        pfc: PfcIx,
        /// Its converter power, pu.
        converter_pu: f64,
    },
}

/// A failed solve: the problem and the outcome it stopped at, and why.
#[derive(Debug, Clone)]
pub struct Stopped {
    /// The problem solved last (`None`: the case's own).
    pub held: Option<Problem>,
    /// Its outcome.
    pub outcome: Outcome,
    /// Why the driver stopped.
    pub reason: StopReason,
}

impl Stopped {
    /// The problem whose state [`Stopped::outcome`] is.
    pub fn problem<'a>(&'a self, base: &'a Problem) -> &'a Problem {
        self.held.as_ref().unwrap_or(base)
    }
}

/// The limit a converter leaves its range by, with ratio `n`, and the ratio at that limit.
fn leaving(net: &Network, c: Converter, n: f64) -> (Limit, f64) {
    let (lo, hi) = net.converter_range(c);
    match (c, n > hi) {
        (Converter::Pfc(_), true) => (Limit::NhMax, hi),
        (Converter::Pfc(_), false) => (Limit::NhMin, lo),
        (Converter::Dcdc(_), true) => (Limit::RatioMax, hi),
        (Converter::Dcdc(_), false) => (Limit::RatioMin, lo),
    }
}

/// `base` with converter `c` held at `limit`, ratio `n`.
fn hold(net: &mut Network, c: Converter, limit: Limit, n: f64) {
    match c {
        Converter::Pfc(p) => net.pfcs[p.0].held = Some((limit, n)),
        Converter::Dcdc(d) => net.dcdcs[d.0].held = Some((limit, n)),
    }
}

/// Whether converter `c` is held in `net`.
fn is_held(net: &Network, c: Converter) -> bool {
    match c {
        Converter::Pfc(p) => net.pfcs[p.0].held.is_some(),
        Converter::Dcdc(d) => net.dcdcs[d.0].held.is_some(),
    }
}

/// Solves `base` from `start` in `ws`, holding converters at binding limits (see the module
/// documentation). `ws` is used for `base` only; the held problems, whose structure differs, get
/// their own workspaces.
pub fn solve_limited(
    base: &Problem,
    ws: &mut Workspace,
    start: Start<'_>,
    options: &SolveOptions,
) -> Result<Limited, Box<Stopped>> {
    let mut converged = false;
    if let Start::Warm(x0) = start {
        converged = base.solve_from_in(ws, x0, options).is_ok_and(Outcome::converged);
    }
    if !converged {
        base.solve_in(ws, options);
    }
    let first = ws.outcome();
    match first.termination {
        Termination::Converged if rating_exceeded(base, first).is_empty() => {
            return Ok(Limited {
                held: None,
                outcome: first.clone(),
            })
        }
        Termination::Converged | Termination::TargetOutOfReach { .. } => {}
        _ => {
            return Err(Box::new(Stopped {
                held: None,
                outcome: first.clone(),
                reason: StopReason::Newton,
            }))
        }
    }
    hold_limits(base, first.clone(), options)
}

/// The rated PFCs in power or current mode whose converter handles more than their rating at
/// the converged state `out` of `problem`, or that are held at their rating but off it: `(pfc,
/// its converter power in pu, its ratio)` each.
fn rating_exceeded(problem: &Problem, out: &Outcome) -> Vec<(PfcIx, f64, f64)> {
    let net = problem.network();
    if net.pfcs.iter().all(|p| p.rating_pu.is_none()) {
        return Vec::new();
    }
    let layout = problem.layout();
    let inj = Injections::new(net, layout, &out.v_pu);
    let mut over = Vec::new();
    for (k, p) in net.pfcs.iter().enumerate() {
        let (Some(rating), true, true) = (
            p.rating_pu,
            p.control.controlled_line().is_some(),
            p.tying() != Tying::Out,
        ) else {
            continue;
        };
        let c = Converter::Pfc(PfcIx(k));
        let n = out.n_h[k];
        let conv = converter_power(n, inj.converter_in_to_out(net, layout, c));
        let held_at_rating = matches!(p.held, Some((Limit::Rating, _)));
        let off = (conv - rating).abs() > 1e-9 * rating;
        if (conv > rating && p.held.is_none()) || (held_at_rating && off) {
            over.push((PfcIx(k), conv, n));
        }
    }
    over
}

/// The hold loop, from the first outcome of `base` (converged above a rating, or out of reach).
fn hold_limits(base: &Problem, first: Outcome, options: &SolveOptions) -> Result<Limited, Box<Stopped>> {
    let base_net = base.network();
    let max_rounds = 3 * base_net.n_converters() + 8;
    let mut net = base_net.clone();
    let mut held: Option<Problem> = None;
    let mut out = first;
    let mut round = 1;
    loop {
        let problem = held.as_ref().unwrap_or(base);
        // A target beyond a ratio limit: hold the converter at that limit and solve again.
        if let Termination::TargetOutOfReach { converter } = out.termination {
            let (limit, at) = leaving(base_net, converter, out.ratio(converter));
            if options.strict_limits || is_held(&net, converter) || round > max_rounds {
                let reachable = reachable_at(&net, converter, limit, at, options);
                return Err(Box::new(Stopped {
                    held,
                    outcome: out,
                    reason: StopReason::OutOfReach {
                        converter,
                        limit,
                        reachable,
                    },
                }));
            }
            hold(&mut net, converter, limit, at);
        } else if !out.converged() {
            return Err(Box::new(Stopped {
                held,
                outcome: out,
                reason: StopReason::Newton,
            }));
        } else {
            // A PFC converter above its rating: hold it at the rating (its converter power is
            // about proportional to n), refined by a few solves.
            let mut again = false;
            for (pfc, converter_pu, n) in rating_exceeded(problem, &out) {
                if options.strict_limits {
                    return Err(Box::new(Stopped {
                        held,
                        outcome: out,
                        reason: StopReason::RatingExceeded { pfc, converter_pu },
                    }));
                }
                if round <= max_rounds && converter_pu > 0.0 {
                    let rating = base_net.pfcs[pfc.0].rating_pu.unwrap_or(f64::NAN);
                    hold(
                        &mut net,
                        Converter::Pfc(pfc),
                        Limit::Rating,
                        n * rating / converter_pu,
                    );
                    again = true;
                }
            }
            if !again {
                return Ok(Limited { held, outcome: out });
            }
        }
        round += 1;
        let next = Problem::from_network(net.clone());
        out = next.solve(options);
        held = Some(next);
    }
}

/// What a PFC in power or current mode reaches held at a ratio limit: `(n, what the line
/// carries)` in pu, for the message of a target out of reach; `None` for a DC/DC converter or
/// when the solve at the limit fails too.
fn reachable_at(
    net: &Network,
    c: Converter,
    limit: Limit,
    n: f64,
    options: &SolveOptions,
) -> Option<(f64, f64)> {
    let Converter::Pfc(p) = c else {
        return None;
    };
    let control = net.pfcs[p.0].control;
    let (line, at) = control.controlled_line()?;
    let current = matches!(control, crate::network::PuPfcControl::Current { .. });
    let mut held = net.clone();
    hold(&mut held, c, limit, n);
    let problem = Problem::from_network(held);
    let out = problem.solve(options);
    if !out.converged() {
        return None;
    }
    let net = problem.network();
    let o = net.other_end(line, at);
    let l = &net.lines[line.0];
    Some((n, l.controlled(out.v_pu[at.0], out.v_pu[o.0], current)))
}
