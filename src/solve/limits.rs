//! The limit driver: Newton–Raphson ([`Problem::solve_in`]) inside a loop that holds converters at
//! their binding limits, as MATPOWER's `runpf` holds generator limits around `newtonpf`. Every
//! command solves through [`solve_limited`]: `solve`, the studies and the time series alike.
//!
//! # What a held converter is
//!
//! A converter whose target its limits do not allow is held at a limit by the limit's own
//! equation in place of the target's, like a PV bus switched to PQ at its reactive limit
//! ([`Hold`]):
//!
//! ```text
//! ratio limit (PFC n_h_min/n_h_max, DC/DC ratio_min/ratio_max)   n − bound = 0        (a known ratio)
//! PFC converter rating                                           side · n/(1+n) · P_through − rating = 0
//! ```
//!
//! The second row is eq. 3 (`|ΔV·I| = rating`) on one branch; its derivative is assembled with the
//! Jacobian ([`crate::equations::System`]), so a held rating is exact to the tolerance.
//!
//! # Which limit
//!
//! Of the states that meet every limit of the converter, the driver takes the one whose
//! controlled quantity (a PFC's line power or current, a DC/DC converter's throughput) is nearest
//! its target. With the controlled quantity monotonic in the ratio, those states are the two ends
//! of the allowed range: on each side of `n = 0`, the ratio limit, or the rating where it binds
//! first. The driver solves both ends from the flat start and keeps the nearer one — a choice that
//! depends on where the target lies, not on where a Newton iterate happened to leave the range, so
//! it is the same with every solver and every element order. An end that does not solve, or a
//! rating hold whose ratio leaves the ratio limits, is not a candidate; when neither end is, the
//! converter cannot be held ([`StopReason::CannotHold`]).
//!
//! With [`SolveOptions::strict_limits`] a binding limit is a failure instead, that names the limit
//! on the target's side and what the controlled quantity is there.

use crate::equations::laws::converter_power;
use crate::equations::{Equation, Injections};
use crate::model::ids::{BusIx, Converter, DcdcIx, PfcIx};
use crate::model::Limit;
use crate::network::{Hold, Network, PuBus, PuDcdcControl, PuPfcControl, Tying};
use crate::solve::newton::Workspace;
use crate::solve::options::SolveOptions;
use crate::solve::outcome::{Divergence, Outcome, Termination};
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
    /// With strict limits, a converter's target is beyond a limit: the limit on the target's side
    /// and, when it solves, the ratio there and what the controlled quantity is there (pu).
    OutOfReach {
        /// The converter.
        converter: Converter,
        /// The limit on the target's side.
        limit: Limit,
        /// The ratio at that limit and what the controlled line carries there, pu.
        reachable: Option<(f64, f64)>,
    },
    /// With strict limits, a PFC's converter would handle more than its rating.
    RatingExceeded {
        /// The PFC.
        pfc: PfcIx,
        /// Its converter power, pu.
        converter_pu: f64,
    },
    /// No state meets the converter's limits: neither end of its allowed range solves.
    CannotHold {
        /// The converter.
        converter: Converter,
    },
    /// The Newton run failed, and the set-points lie beyond the grid's loadability: scaling every
    /// injection, droop `P_set` and converter target together from zero (a continuation in the loading), the
    /// solution is lost before the full set-points. [`Stopped::outcome`] is the failed run.
    BeyondLoadability {
        /// The largest fraction of the set-points that solved.
        fraction: f64,
        /// The in-service bus of lowest voltage there (where the voltage collapses).
        bus: BusIx,
        /// Its voltage there, pu.
        v_pu: f64,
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

/// Relative tolerance on a rating: a converter power above `rating · (1 + RATING_TOL)` exceeds it.
const RATING_TOL: f64 = 1e-9;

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
    let offender = match first.termination {
        Termination::Converged => return from_converged(base, first, options),
        Termination::TargetOutOfReach { converter } => converter,
        Termination::Diverged { .. } | Termination::MaxIterations => {
            match stalled_beyond_reach(base, first, options) {
                Some(converter) => converter,
                None => {
                    let failed = first.clone();
                    // Fixed ratios stepped in from zero; when that solves, the driver goes on
                    // from its state as from a first run that converged.
                    if stepped_in(base, ws, options) {
                        return from_converged(base, ws.outcome(), options);
                    }
                    // The set-points scaled in from zero: a solution the flat start missed is
                    // found, or the fraction where the solution is lost is reported.
                    let reason = match loadability(base, ws, options) {
                        Loadability::Solved => return from_converged(base, ws.outcome(), options),
                        Loadability::Lost { fraction, bus, v_pu } => {
                            StopReason::BeyondLoadability { fraction, bus, v_pu }
                        }
                        Loadability::Unknown => StopReason::Newton,
                    };
                    return Err(Box::new(Stopped {
                        held: None,
                        outcome: failed,
                        reason,
                    }));
                }
            }
        }
        _ => {
            return Err(Box::new(Stopped {
                held: None,
                outcome: first.clone(),
                reason: StopReason::Newton,
            }))
        }
    };
    hold_limits(base, first.clone(), offender, options)
}

/// The driver from a converged first run `first` of `base`: done, or a PFC above its rating held.
fn from_converged(base: &Problem, first: &Outcome, options: &SolveOptions) -> Result<Limited, Box<Stopped>> {
    match over_rating(base, first) {
        None => Ok(Limited {
            held: None,
            outcome: first.clone(),
        }),
        Some(pfc) => hold_limits(base, first.clone(), Converter::Pfc(pfc), options),
    }
}

/// The fractions of the fixed ratios that [`stepped_in`] solves in turn before the whole.
const STEPS_IN: [f64; 4] = [0.0, 0.25, 0.5, 0.75];

/// Solves `base` with its PFCs of fixed ratio stepped in from zero, each step started from the
/// last one's solution ([`STEPS_IN`], then the fixed ratios themselves), leaving the last run's
/// outcome in `ws`: true when every step converged. A large fixed `n_H` can leave the flat
/// start outside Newton's region of convergence although the grid has a power flow there (a
/// warm-started sweep finds it): 200 buses, seed 1, PFC2 fixed at −0.2 diverged from the flat
/// start while −0.19 and −0.22 solved. False at once when no PFC has a fixed non-zero ratio.
fn stepped_in(base: &Problem, ws: &mut Workspace, options: &SolveOptions) -> bool {
    let fixed: Vec<(PfcIx, f64)> = (base.network().pfcs.iter().enumerate())
        .filter_map(|(k, p)| match p.control {
            PuPfcControl::Fixed { n_h } if n_h != 0.0 && p.tying() != Tying::Out => Some((PfcIx(k), n_h)),
            _ => None,
        })
        .collect();
    if fixed.is_empty() {
        return false;
    }
    let mut step = base.clone();
    let mut x: Option<Vec<f64>> = None;
    for s in STEPS_IN {
        for &(p, n_h) in &fixed {
            if step.set_pfc_ratio(p, s * n_h).is_err() {
                return false;
            }
        }
        let out = match &x {
            None => step.solve_in(ws, options),
            Some(x0) => match step.solve_from_in(ws, x0, options) {
                Ok(out) => out,
                Err(_) => return false,
            },
        };
        if !out.converged() {
            return false;
        }
        x = Some(out.x.clone());
    }
    x.is_some_and(|x0| base.solve_from_in(ws, &x0, options).is_ok_and(Outcome::converged))
}

/// What [`loadability`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Loadability {
    /// The full set-points solved (the outcome is in the workspace).
    Solved,
    /// The solution is lost beyond `fraction` of the set-points; `bus` is the lowest there.
    Lost { fraction: f64, bus: BusIx, v_pu: f64 },
    /// The continuation could not tell: the unloaded grid does not solve, or a converter's target
    /// left its reach on the way (the limit driver's business, not the grid's loadability).
    Unknown,
}

/// The first continuation step of [`loadability`], and its smallest: the fraction is located to
/// within this (0.1 % of the set-points).
const LOAD_STEP_FIRST: f64 = 0.25;
/// See [`LOAD_STEP_FIRST`].
const LOAD_STEP_MIN: f64 = 1e-3;
/// At most this many Newton runs in [`loadability`] (it takes 10–40 on the failures it was
/// written for).
const LOAD_RUNS_MAX: usize = 200;

/// Sets `p` (a copy of `base`) to `base` with every P bus's injection, every droop bus's `P_set`
/// and every PFC's and power-mode DC/DC converter's target multiplied by `lambda` (slack
/// voltages, droop `V_set`, fixed ratios kept), on the same structure: O(elements), the values
/// taken from `base`, so that the steps of a continuation share one copy.
fn scale(p: &mut Problem, base: &Problem, lambda: f64) -> Option<()> {
    let net = base.network();
    for (k, bus) in net.buses.iter().enumerate() {
        let setting = match *bus {
            PuBus::P { p_pu } => PuBus::P { p_pu: lambda * p_pu },
            PuBus::Droop {
                v_set_pu,
                p_set_pu,
                k_pu,
                deadband_pu,
            } => PuBus::Droop {
                v_set_pu,
                p_set_pu: lambda * p_set_pu,
                k_pu,
                deadband_pu,
            },
            PuBus::Slack { .. } => continue,
        };
        p.set_bus(BusIx(k), setting).ok()?;
    }
    for (k, pfc) in net.pfcs.iter().enumerate() {
        if let Some(t) = target(net, Converter::Pfc(PfcIx(k))) {
            if pfc.tying() != Tying::Out {
                p.set_pfc_target(PfcIx(k), lambda * t).ok()?;
            }
        }
    }
    for (k, d) in net.dcdcs.iter().enumerate() {
        if let PuDcdcControl::Power {
            target_pu, p_set_mw, ..
        } = d.control
        {
            p.set_dcdc_target(DcdcIx(k), lambda * target_pu, lambda * p_set_mw)
                .ok()?;
        }
    }
    Some(())
}

/// Continuation in the loading of `base` whose Newton run from the flat start failed: the
/// set-points ([`scale`]) from zero to the full ones, each step warm-started from the last
/// solution, the step halved where a run fails, down to [`LOAD_STEP_MIN`]. A DC grid's power flow
/// with constant-power injections has a nose: beyond some fraction of the set-points no solution
/// exists, the voltages collapsing towards it (the lowest bus near half its source's voltage) as
/// the Jacobian turns singular. Reaching the full set-points solves `base` itself from the last
/// step (its outcome left in `ws`). Generated grids with a converter bus, or the slack, out
/// (200 buses, seeds 4 and 6; 1000 buses, seed 0), and their random ±50 % loadings, failed
/// "diverged" where an independent continuation found the nose at 35–99.7 % of the set-points.
fn loadability(base: &Problem, ws: &mut Workspace, options: &SolveOptions) -> Loadability {
    let mut problem = base.clone();
    if scale(&mut problem, base, 0.0).is_none() {
        return Loadability::Unknown;
    }
    let out = problem.solve_in(ws, options);
    if !out.converged() {
        return Loadability::Unknown;
    }
    let mut x = out.x.clone();
    let (mut lambda, mut step) = (0.0_f64, LOAD_STEP_FIRST);
    for _ in 0..LOAD_RUNS_MAX {
        if step < LOAD_STEP_MIN {
            break;
        }
        let next = (lambda + step).min(1.0);
        if scale(&mut problem, base, next).is_none() {
            return Loadability::Unknown;
        }
        let out = match problem.solve_from_in(ws, &x, options) {
            Ok(out) => out,
            Err(_) => return Loadability::Unknown,
        };
        match out.termination {
            Termination::Converged => {
                x.clone_from(&out.x);
                lambda = next;
                if lambda >= 1.0 {
                    let solved = base.solve_from_in(ws, &x, options).is_ok_and(Outcome::converged);
                    return if solved {
                        Loadability::Solved
                    } else {
                        Loadability::Unknown
                    };
                }
                step = (2.0 * step).min(LOAD_STEP_FIRST);
            }
            Termination::TargetOutOfReach { .. } => return Loadability::Unknown,
            _ => step *= 0.5,
        }
    }
    if lambda <= 0.0 {
        return Loadability::Unknown;
    }
    // The lowest in-service bus at the last state that solved (the voltages follow from the
    // unknowns alone, whatever the set-points).
    let v = base.state_at(&x).v;
    let on = &base.network().bus_on;
    match (0..v.len())
        .filter(|&b| on.get(b).copied().unwrap_or(false))
        .min_by(|&a, &b| v[a].total_cmp(&v[b]))
    {
        Some(b) => Loadability::Lost {
            fraction: lambda,
            bus: BusIx(b),
            v_pu: v[b],
        },
        None => Loadability::Unknown,
    }
}

/// How many converters [`suspects`] adds for their ratio's nearness to a limit alone (two
/// solves each, on a failed run, at the top level only).
const NEAR_LIMIT_SUSPECTS: usize = 4;

/// How deep the reachability checks nest: a check solves the ends of a converter's range, and an
/// end that fails at another converter's target may be put down to that one in turn (two targets
/// beyond reach at once), whose ends are solved one level deeper.
const MAX_DEPTH: usize = 2;

/// The converter a failed run `out` of `base` is put down to, when its target lies beyond every
/// state the converter's limits allow: outside the span of what it controls at the ends of its
/// allowed range, solved from the flat start (the controlled quantity being monotonic in the
/// ratio, those ends bound what is reachable). A target far out of reach can make the iterate
/// fail — a voltage driven negative, a step taking `1 + n` below zero, no descent — before its
/// ratio leaves the range, which is how [`Termination::TargetOutOfReach`] tells it otherwise;
/// the driver then holds (or, strictly, reports) the converter as for that termination. The
/// converters tried are those of [`suspects`]. `None` when none of them is beyond reach (the run
/// failed for another reason, and that failure stands) or no end of theirs solves.
fn stalled_beyond_reach(base: &Problem, out: &Outcome, options: &SolveOptions) -> Option<Converter> {
    beyond_reach(base, out, None, options, 0).map(|(c, _)| c)
}

/// The converters a failed run `out` of `problem` may be put down to, most likely first, each
/// once: the one whose ratio the rejected step drove out of its domain (`1 + n ≤ 0`); the one
/// whose target row the run stalled at (its largest mismatch), or those tying the group whose
/// balance it stalled at (where the power a far target pulls through them lands); the one whose
/// target row has the largest mismatch at the flat start (a target far beyond reach dominates
/// the start's residual, while the run can end stalled at a balance its steps disturbed); and,
/// at the top level (`depth` 0), those whose ratio the run left in the outer quarter of its
/// range, nearest a limit first, at most [`NEAR_LIMIT_SUSPECTS`].
fn suspects(problem: &Problem, out: &Outcome, depth: usize) -> Vec<Converter> {
    let layout = problem.layout();
    let equations = &layout.equations;
    let converter = |row: usize| match equations.get(row)? {
        Equation::Control(p) => Some(Converter::Pfc(*p)),
        Equation::Throughput(d) => Some(Converter::Dcdc(*d)),
        _ => None,
    };
    let mut suspects: Vec<Converter> = Vec::new();
    let add = |c: Converter, suspects: &mut Vec<Converter>| {
        if !suspects.contains(&c) {
            suspects.push(c);
        }
    };
    if let Termination::Diverged {
        reason: Divergence::Ratio { converter, .. },
    } = out.termination
    {
        add(converter, &mut suspects);
    }
    match out.worst_row.and_then(|row| equations.get(row).map(|e| (row, e))) {
        Some((_, Equation::Balance(g))) => {
            // A balance row's group exists: the layout made the row of it.
            for tie in layout
                .members(*g)
                .iter()
                .filter_map(|b| layout.parent.get(b.0).copied().flatten())
            {
                add(tie.converter, &mut suspects);
            }
        }
        Some((row, _)) => {
            if let Some(c) = converter(row) {
                add(c, &mut suspects);
            }
        }
        None => {}
    }
    if let Ok(f) = problem.residual(&problem.initial_guess()) {
        let at_start = (0..f.len())
            .filter(|&r| converter(r).is_some())
            .max_by(|&a, &b| f[a].abs().total_cmp(&f[b].abs()))
            .and_then(converter);
        if let Some(c) = at_start {
            add(c, &mut suspects);
        }
    }
    if depth == 0 {
        let net = problem.network();
        let mut near_limit: Vec<(f64, Converter)> = net
            .converters()
            .map(|(c, ..)| c)
            .filter(|c| !suspects.contains(c) && target(net, *c).is_some())
            .filter_map(|c| {
                let (lo, hi) = net.converter_range(c);
                let n = out.ratio(c);
                let room = (n - lo).min(hi - n) / (hi - lo);
                (lo.is_finite() && hi.is_finite() && hi > lo && room < 0.25).then_some((room, c))
            })
            .collect();
        near_limit.sort_by(|a, b| a.0.total_cmp(&b.0));
        suspects.extend(near_limit.iter().take(NEAR_LIMIT_SUSPECTS).map(|&(_, c)| c));
    }
    suspects
}

/// The first of the [`suspects`] of the failed run `out` of `problem`, other than `except`, whose
/// target lies outside the span of what it controls at the ends of its allowed range (by more than
/// the solver's tolerance), with those ends; `depth` is the nesting of the check ([`MAX_DEPTH`]).
fn beyond_reach(
    problem: &Problem,
    out: &Outcome,
    except: Option<Converter>,
    options: &SolveOptions,
    depth: usize,
) -> Option<(Converter, Vec<End>)> {
    let net = problem.network();
    suspects(problem, out, depth)
        .into_iter()
        .filter(|&c| Some(c) != except)
        .find_map(|c| {
            let t = target(net, c)?;
            let ends = candidates(net, c, None, options, depth);
            let lo = ends.iter().map(|e| e.achieved).fold(f64::INFINITY, f64::min);
            let hi = ends.iter().map(|e| e.achieved).fold(f64::NEG_INFINITY, f64::max);
            // Beyond the span by more than the solver's tolerance (an empty span: no end solved).
            let margin = options.tolerance_pu.max(1e-9 * t.abs());
            (lo <= hi && (t < lo - margin || t > hi + margin)).then_some((c, ends))
        })
}

/// The first rated PFC, not held at its rating, whose converter handles more than its rating at
/// the converged state `out` of `problem`.
fn over_rating(problem: &Problem, out: &Outcome) -> Option<PfcIx> {
    let net = problem.network();
    if net.pfcs.iter().all(|p| p.rating_pu.is_none()) {
        return None;
    }
    let inj = Injections::new(net, problem.layout(), &out.v_pu);
    net.pfcs.iter().enumerate().find_map(|(k, p)| {
        let rating = p.rating_pu?;
        let controlling = p.control.controlled_line().is_some() && p.tying() != Tying::Out;
        let at_rating = matches!(p.held, Some(Hold::Rating { .. }));
        let c = converter_pu(problem, &inj, out, PfcIx(k));
        (controlling && !at_rating && c > rating * (1.0 + RATING_TOL)).then_some(PfcIx(k))
    })
}

/// `|ΔV·I|` of PFC `p` at `out`, pu.
fn converter_pu(problem: &Problem, inj: &Injections, out: &Outcome, p: PfcIx) -> f64 {
    let p_io = inj.converter_in_to_out(problem.network(), problem.layout(), Converter::Pfc(p));
    converter_power(out.n_h[p.0], p_io)
}

/// A candidate held state of one converter: how, the problem and its converged outcome.
struct End {
    hold: Hold,
    problem: Problem,
    outcome: Outcome,
    /// The controlled quantity there, pu.
    achieved: f64,
}

/// Solves `net` from the flat start; another converter than `c` that its limits stop is held at
/// the limit its iterate left by, and the solve repeated (at most once per converter), so that
/// the ends of `c`'s range can be told while others bind too. A run that fails instead is put
/// down to another converter beyond reach as in [`stalled_beyond_reach`] (nested at most
/// [`MAX_DEPTH`] deep), which is then held at the end of its range nearest its target. The main
/// loop re-decides those.
fn solve_with(net: Network, c: Converter, options: &SolveOptions, depth: usize) -> (Problem, Outcome) {
    let mut problem = Problem::from_network(net);
    let mut outcome = problem.solve(options);
    for _ in 0..problem.network().n_converters() {
        match outcome.termination {
            Termination::TargetOutOfReach { converter } if converter != c => {
                let n = outcome.ratio(converter);
                let (lo, hi) = problem.network().converter_range(converter);
                let (limit, bound) = match (converter, n > hi) {
                    (Converter::Pfc(_), true) => (Limit::NhMax, hi),
                    (Converter::Pfc(_), false) => (Limit::NhMin, lo),
                    (Converter::Dcdc(_), true) => (Limit::RatioMax, hi),
                    (Converter::Dcdc(_), false) => (Limit::RatioMin, lo),
                };
                let net = with_hold(problem.network(), converter, Hold::Ratio { limit, n: bound });
                problem = Problem::from_network(net);
                outcome = problem.solve(options);
            }
            Termination::Diverged { .. } | Termination::MaxIterations if depth < MAX_DEPTH => {
                let Some((other, ends)) = beyond_reach(&problem, &outcome, Some(c), options, depth + 1)
                else {
                    break;
                };
                let Some(end) = target(problem.network(), other).and_then(|t| nearest_of(ends, t)) else {
                    break;
                };
                problem = end.problem;
                outcome = end.outcome;
            }
            _ => break,
        }
    }
    (problem, outcome)
}

/// The target of a controlling converter (pu) and the quantity it controls at a state.
fn target(net: &Network, c: Converter) -> Option<f64> {
    match c {
        Converter::Pfc(p) => match net.pfcs[p.0].control {
            PuPfcControl::Power { target_pu, .. } | PuPfcControl::Current { target_pu, .. } => {
                Some(target_pu)
            }
            _ => None,
        },
        Converter::Dcdc(d) => match net.dcdcs[d.0].control {
            PuDcdcControl::Power { target_pu, .. } => Some(target_pu),
            _ => None,
        },
    }
}

/// What converter `c` controls at the converged state `out` of `problem`, pu: a PFC's line power
/// (or current) into its measuring end, a DC/DC converter's power input → output.
fn achieved(problem: &Problem, out: &Outcome, c: Converter) -> f64 {
    let net = problem.network();
    match c {
        Converter::Pfc(p) => {
            let control = net.pfcs[p.0].control;
            let Some((line, at)) = control.controlled_line() else {
                return f64::NAN;
            };
            let current = matches!(control, PuPfcControl::Current { .. });
            let o = net.other_end(line, at);
            net.lines[line.0].controlled(out.v_pu[at.0], out.v_pu[o.0], current)
        }
        Converter::Dcdc(_) => {
            Injections::new(net, problem.layout(), &out.v_pu).converter_in_to_out(net, problem.layout(), c)
        }
    }
}

/// `net` with converter `c` held by `hold`.
fn with_hold(net: &Network, c: Converter, hold: Hold) -> Network {
    let mut held = net.clone();
    match c {
        Converter::Pfc(p) => held.pfcs[p.0].held = Some(hold),
        Converter::Dcdc(d) => held.dcdcs[d.0].held = Some(hold),
    }
    held
}

/// The power through converter `c` at a state (pu), and the state's ratio of `c`.
fn through(problem: &Problem, out: &Outcome, c: Converter) -> f64 {
    Injections::new(problem.network(), problem.layout(), &out.v_pu).converter_in_to_out(
        problem.network(),
        problem.layout(),
        c,
    )
}

/// The candidate held states of converter `c`, with the other converters as `net` holds them: the
/// boundary points of the set of ratios that meet every limit of `c` — its ratio limits where its
/// rating allows them, and the ratios where its converter power equals its rating (a PFC). Since
/// the controlled quantity is monotonic in the ratio, the state nearest the target among those
/// that meet the limits is one of them.
///
/// `|ΔV·I| = |n/(1+n)·P_through(n)|` need not be monotonic: the power through the device falls
/// as `n` shifts flow away, and reverses. The rating's roots are located on a piecewise-linear
/// model of `P_through(n)` through solved samples (`n = 0`, the ratio limits and, when known, the
/// unconstrained `n*`), then each is solved exactly with the rating row, started at the predicted
/// root. Every candidate is solved from the flat start; one that does not solve is left out.
fn candidates(
    net: &Network,
    c: Converter,
    n_star: Option<(f64, f64)>,
    options: &SolveOptions,
    depth: usize,
) -> Vec<End> {
    let (lo, hi) = net.converter_range(c);
    let limits = match c {
        Converter::Pfc(_) => [(Limit::NhMin, lo), (Limit::NhMax, hi)],
        Converter::Dcdc(_) => [(Limit::RatioMin, lo), (Limit::RatioMax, hi)],
    };
    let rating = match c {
        Converter::Pfc(p) => net.pfcs[p.0].rating_pu,
        Converter::Dcdc(_) => None,
    };
    let mut out = Vec::new();
    // Samples of (n, P_through) for the model of the rating's roots.
    let mut samples: Vec<(f64, f64)> = n_star.into_iter().collect();
    for (limit, bound) in limits {
        // No limit on this side (a DC/DC converter without ratio_min or ratio_max).
        if !bound.is_finite() || bound <= -1.0 {
            continue;
        }
        let hold = Hold::Ratio { limit, n: bound };
        let (problem, outcome) = solve_with(with_hold(net, c, hold), c, options, depth);
        if !outcome.converged() {
            continue;
        }
        let p_io = through(&problem, &outcome, c);
        samples.push((bound, p_io));
        if rating.is_some_and(|r| converter_power(bound, p_io) > r * (1.0 + RATING_TOL)) {
            continue; // the rating does not allow this limit
        }
        out.push(End {
            achieved: achieved(&problem, &outcome, c),
            hold,
            problem,
            outcome,
        });
    }
    let (Converter::Pfc(p), Some(r)) = (c, rating) else {
        return out;
    };
    if lo < 0.0 && hi > 0.0 {
        let hold = Hold::Ratio {
            limit: Limit::NhMax,
            n: 0.0,
        };
        let (problem, outcome) = solve_with(with_hold(net, c, hold), c, options, depth);
        if outcome.converged() {
            samples.push((0.0, through(&problem, &outcome, c)));
        }
    }
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    samples.dedup_by(|a, b| a.0 == b.0);
    for n_p in rating_roots(&samples, r, lo, hi) {
        let p_model = model(&samples, n_p);
        let side = (n_p / (1.0 + n_p) * p_model).signum();
        let hold = Hold::Rating { side, initial: n_p };
        let (problem, outcome) = solve_with(with_hold(net, c, hold), c, options, depth);
        let n = outcome.n_h[p.0];
        if outcome.converged() && (lo..=hi).contains(&n) {
            out.push(End {
                achieved: achieved(&problem, &outcome, c),
                hold,
                problem,
                outcome,
            });
        }
    }
    out
}

/// `P_through` at `n` on the piecewise-linear model through `samples` (sorted by `n`),
/// extrapolated linearly beyond them.
fn model(samples: &[(f64, f64)], n: f64) -> f64 {
    match samples {
        [] => 0.0,
        [(_, p)] => *p,
        _ => {
            let k = samples
                .windows(2)
                .position(|w| n <= w[1].0)
                .unwrap_or(samples.len() - 2);
            let ((a, pa), (b, pb)) = (samples[k], samples[k + 1]);
            pa + (pb - pa) * (n - a) / (b - a)
        }
    }
}

/// The ratios in `lo..=hi` where `|n/(1+n)·P(n)| = rating` on the model through `samples`, found
/// by a fine scan and bisection of the model (no solves).
fn rating_roots(samples: &[(f64, f64)], rating: f64, lo: f64, hi: f64) -> Vec<f64> {
    if samples.len() < 2 {
        return Vec::new();
    }
    let g = |n: f64| (n / (1.0 + n) * model(samples, n)).abs() - rating;
    let (a, b) = (
        lo.max(samples[0].0).max(-0.999),
        hi.min(samples[samples.len() - 1].0),
    );
    let steps = 2048;
    let mut roots = Vec::new();
    let mut prev = (a, g(a));
    for k in 1..=steps {
        let n = a + (b - a) * k as f64 / steps as f64;
        let cur = (n, g(n));
        if prev.1.signum() != cur.1.signum() {
            let (mut x0, mut x1) = (prev.0, cur.0);
            for _ in 0..60 {
                let m = 0.5 * (x0 + x1);
                if g(m).signum() == g(x0).signum() {
                    x0 = m;
                } else {
                    x1 = m;
                }
            }
            roots.push(0.5 * (x0 + x1));
        }
        prev = cur;
    }
    roots
}

/// Of the candidate held states of `c`, the one whose controlled quantity is nearest its target.
fn nearest(net: &Network, c: Converter, n_star: Option<(f64, f64)>, options: &SolveOptions) -> Option<End> {
    let t = target(net, c)?;
    nearest_of(candidates(net, c, n_star, options, 0), t)
}

/// Of `ends`, the one whose controlled quantity is nearest the target `t`.
fn nearest_of(ends: Vec<End>, t: f64) -> Option<End> {
    ends.into_iter()
        .min_by(|a, b| (a.achieved - t).abs().total_cmp(&(b.achieved - t).abs()))
}

/// The unconstrained ratio of `c` and the power through it, when `out` is a solved state (also
/// one whose ratio lies beyond its limits: `TargetOutOfReach` at a converged iterate).
fn unconstrained(
    problem: &Problem,
    out: &Outcome,
    c: Converter,
    options: &SolveOptions,
) -> Option<(f64, f64)> {
    let solved = out.max_mismatch_pu() <= options.tolerance_pu;
    (solved && out.ratio(c).is_finite()).then(|| (out.ratio(c), through(problem, out, c)))
}

/// The next converter that breaks a limit at the converged state `out` of `problem`: one over its
/// rating (a ratio beyond its limits ends the Newton run with `TargetOutOfReach` instead).
fn next_offender(problem: &Problem, out: &Outcome) -> Option<Converter> {
    match out.termination {
        Termination::TargetOutOfReach { converter } => Some(converter),
        _ => over_rating(problem, out).map(Converter::Pfc),
    }
}

/// The hold loop, from the first outcome of `base` (converged above a rating, or out of reach) and
/// the converter that breaks a limit.
fn hold_limits(
    base: &Problem,
    first: Outcome,
    offender: Converter,
    options: &SolveOptions,
) -> Result<Limited, Box<Stopped>> {
    let mut net = base.network().clone();
    let max_rounds = 3 * net.n_converters() + 8;
    let mut held: Option<Problem> = None;
    let mut out = first;
    let mut c = offender;
    for _ in 0..max_rounds {
        let n_star = unconstrained(held.as_ref().unwrap_or(base), &out, c, options);
        if options.strict_limits {
            return Err(Box::new(strict(&net, held, out, c, n_star, options)));
        }
        let Some(end) = nearest(&net, c, n_star, options) else {
            return Err(Box::new(Stopped {
                held,
                outcome: out,
                reason: StopReason::CannotHold { converter: c },
            }));
        };
        // The end's network: `c` held, and any other converter its solve had to hold.
        net = end.problem.network().clone();
        out = end.outcome;
        held = Some(end.problem);
        let problem = held.as_ref().unwrap_or(base);
        match next_offender(problem, &out) {
            None => return Ok(Limited { held, outcome: out }),
            Some(next) => c = next,
        }
    }
    Err(Box::new(Stopped {
        held,
        outcome: out,
        reason: StopReason::CannotHold { converter: c },
    }))
}

/// The failure of a binding limit under strict limits: the limit on the target's side, with what
/// the controlled quantity is there.
fn strict(
    net: &Network,
    held: Option<Problem>,
    out: Outcome,
    c: Converter,
    n_star: Option<(f64, f64)>,
    options: &SolveOptions,
) -> Stopped {
    if let (Converter::Pfc(p), Termination::Converged) = (c, &out.termination) {
        let problem = held
            .as_ref()
            .map_or_else(|| Problem::from_network(net.clone()), Clone::clone);
        let inj = Injections::new(problem.network(), problem.layout(), &out.v_pu);
        let converter_pu = converter_pu(&problem, &inj, &out, p);
        return Stopped {
            held,
            outcome: out,
            reason: StopReason::RatingExceeded { pfc: p, converter_pu },
        };
    }
    let end = nearest(net, c, n_star, options);
    let limit = end.as_ref().map_or_else(
        || {
            let (_, hi) = net.converter_range(c);
            let n = out.ratio(c);
            match (c, n > hi) {
                (Converter::Pfc(_), true) => Limit::NhMax,
                (Converter::Pfc(_), false) => Limit::NhMin,
                (Converter::Dcdc(_), true) => Limit::RatioMax,
                (Converter::Dcdc(_), false) => Limit::RatioMin,
            }
        },
        |e| match e.hold {
            Hold::Ratio { limit, .. } => limit,
            Hold::Rating { .. } => Limit::Rating,
        },
    );
    let reachable = end.map(|e| (e.outcome.ratio(c), e.achieved));
    Stopped {
        held,
        outcome: out,
        reason: StopReason::OutOfReach {
            converter: c,
            limit,
            reachable,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ids::PfcIx;
    use crate::{parse_case, Network};

    /// A run stopped at SPDC-1's target row is put down to the target only when the target lies
    /// beyond what the ends of its range carry: DCS3's 0.5 pu is within them (the failure stands),
    /// 50 pu is not (SPDC-1 is to be held), whether the run stopped at that row, at the balance
    /// of the buses SPDC-1 ties, or at the balance of a bus no converter ties (SPDC-1's target
    /// row being the worst at the flat start).
    #[test]
    fn a_failed_run_is_put_down_to_its_target_only_beyond_reach() {
        let grid = parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
        let mut problem = Problem::from_network(Network::from_grid(&grid));
        let one = SolveOptions {
            max_iterations: 1,
            ..SolveOptions::default()
        };
        let mut out = problem.solve(&one);
        assert_eq!(out.termination, Termination::MaxIterations);
        let control = problem
            .layout()
            .equations
            .iter()
            .position(|e| matches!(e, Equation::Control(_)))
            .unwrap();
        // The balance rows of a bus no converter ties, and of the group SPDC-1 ties.
        let layout = problem.layout();
        let balance = |tied: bool| {
            layout.equations.iter().position(|e| {
                matches!(e, Equation::Balance(g) if (layout.groups[*g].end - layout.groups[*g].start > 1) == tied)
            })
        };
        let (single, tied) = (balance(false).unwrap(), balance(true).unwrap());
        let options = SolveOptions::default();
        let mut blamed = |problem: &Problem, row: usize| {
            out.worst_row = Some(row);
            stalled_beyond_reach(problem, &out, &options)
        };
        assert_eq!(blamed(&problem, control), None);
        assert_eq!(blamed(&problem, tied), None);
        problem.set_pfc_target(PfcIx(0), 50.0).unwrap();
        let spdc1 = Some(Converter::Pfc(PfcIx(0)));
        assert_eq!(blamed(&problem, control), spdc1);
        assert_eq!(blamed(&problem, tied), spdc1);
        assert_eq!(blamed(&problem, single), spdc1);
        problem.set_pfc_target(PfcIx(0), 0.5).unwrap();
        assert_eq!(blamed(&problem, single), None);
    }
}
