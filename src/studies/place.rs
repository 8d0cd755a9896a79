//! Candidate PFC locations ranked by the `n_H` they need to shift a line's flow, from the
//! sensitivities of the solved base state on the solve's own sparse factorization (implicit
//! function theorem on the augmented Jacobian of eqs. 15–24, by block elimination).
//!
//! # The candidate
//!
//! A candidate sits at one end `X` of a line `L = (X, O)`, as the case's own `Bb-B4`/`Bb-B4s`
//! pair does ([`candidate_grid`]): a new bus `X-s` takes the line's end, and a PFC `c` with input
//! `X` and output `X-s` joins them, in power mode at the line's present flow `P₀` into `X-s`.
//! With `c` fixed at a ratio `n`, the candidate grid has the residual `F̃(x, n)` over exactly the
//! base problem's unknowns `x`: `X-s` joins `X`'s group, tied by the known ratio
//! (`V_Xs = (1 + n)·V_X`, eqs. 2, 17–18), and at `n = 0` every voltage, every residual and the
//! Jacobian are the base's: `F̃(x, 0) = F(x)`, `∂F̃/∂x = J`. In power mode, `n` is the extra
//! unknown and the control row `h(x, n) − P* = 0` with `h = −P_L→Xs = −p(V_Xs, V_O)` (eqs. 16, 20,
//! 23) closes the augmented system (eqs. 15, 19, 24). Differentiating it in the target `P*`:
//!
//! ```text
//! ⎡ J   d ⎤ ⎡ dx/dP* ⎤   ⎡ 0 ⎤        d = ∂F̃/∂n,  w = ∇ₓh,  c = ∂h/∂n      (at n = 0)
//! ⎣ wᵀ  c ⎦ ⎣ dn/dP* ⎦ = ⎣ 1 ⎦
//!
//! block elimination:  s ≡ ∂P/∂n_H = 1/(dn/dP*) = c − wᵀ J⁻¹ d,     dx/dP* = −J⁻¹ d / s
//! ```
//!
//! # The derivatives, analytically
//!
//! With the line law `p(a, b) = V_a (V_a − V_b) g + V_a² g_sh/2` (eq. 5) and `∂V_Xs/∂n = V_X`
//! (eqs. 21–22 at `1 + n = 1`), `n` enters `F̃` only through the line's end voltage `V_Xs`: in the
//! power `p(V_Xs, V_O)` drawn at `X-s` (a member of `X`'s group) and in `p(V_O, V_Xs)` drawn at
//! `O`. A power drawn at bus `b` enters the balance row of `b`'s group (eq. 17) and the throughput
//! row of every DC/DC converter in power mode with `b` beyond it (times its sign); call that
//! column `e_b = ∂F/∂P_b`. The chain rule the solver uses ([`crate::equations::System`]) gives the
//! voltage gradients `u_b = ∂V_b/∂x`: `m_b` in the column of the group root's voltage, and
//! `±V_b/(1 + n_e)` in the column of every ratio unknown on the path root → `b` (eqs. 21–22).
//! Then
//!
//! ```text
//! a_X = ∂p(V_Xs, V_O)/∂V_Xs = (2V_X − V_O) g + V_X g_sh      a_O = ∂p(V_O, V_Xs)/∂V_Xs = −V_O g
//! h_X = ∂h/∂V_Xs = −a_X                                      h_O = ∂h/∂V_O = V_X g
//! d = V_X (a_X e_X + a_O e_O)      w = h_X u_X + h_O u_O      c = h_X V_X
//!
//! s = V_X · (h_X − Σ_{i,j ∈ {X,O}} h_i a_j K_ij),      K_ij = u_iᵀ J⁻¹ e_j
//! ```
//!
//! A PFC that controls `L` itself would add its control row to `d`; such a candidate is invalid
//! (one power-mode PFC per line) and never reaches this formula. The four numbers `K_ij` of a line
//! are sparse dot products of `u_X`, `u_O` with the tangents `z_j = J⁻¹ e_j` of its two end
//! buses: **one tangent solve per bus** that ends a candidate line (batched, several right-hand
//! sides per pass through the factors), whatever the number of lines at it.
//!
//! The linear effect of the shift on a function `f` of the voltages — the total line losses, the
//! loading of the base case's most loaded line — takes **one adjoint solve** each,
//! `λ = J⁻ᵀ ∇ₓf`, for all candidates at once:
//!
//! ```text
//! df/dP* = ∇ₓf · dx/dP* + ∂f/∂n · dn/dP* = (∂f/∂n − λᵀ d) / s,     λᵀ d = V_X (a_X λᵀe_X + a_O λᵀe_O)
//! losses:   ∇ₓf = Σ_b φ_b u_b,  φ_b = Σ_{lines at b} (2g (V_b − V_o) + g_sh V_b),   ∂f/∂n = V_X (2g (V_X − V_O) + g_sh V_X)
//! loading:  f = 100·|I|·κ/I_rated, I = (V_from − V_to) g:  ∇ₓf = ω (u_from − u_to),  ω = 100·sgn(I)·g·κ/I_rated,
//!           ∂f/∂n = ±ω V_X when the most loaded line is L itself (+ at its from end)
//! ```
//!
//! (`κ` the per-unit current's kA per circuit). A shift of `D` MW then needs `n_H ≈ D/s` (per
//! unit), with the converter rating `|n/(1+n)|·|P₀ + D|` (`|ΔV·I|`, eq. 3), and changes `f` by
//! `D · df/dP*`. The other PFCs keep their modes (a power-mode PFC holds its target).
//!
//! Cost: one solve and one factorization of the base problem, at most one tangent per bus and two
//! adjoints, each on that factorization; O(1) per candidate beyond. Nothing is stored n × n.
//!
//! # Candidates without an estimate
//!
//! A candidate whose grid would fail validation keeps the validation message as its note, the
//! same text [`candidate_grid`] returns. With `L` a bridge of the graph of lines and known-ratio
//! converters (one bridge search of the base grid, [`crate::graph::Bridges`]), the candidate
//! splits `L`'s level set in two; a part without a slack or droop bus is a floating section. Else
//! a line already controlled by a PFC is controlled twice. Nothing else about the candidate's
//! topology differs from the valid base grid, so every other candidate is valid. The message is
//! formed from the bridge search, without building the candidate's grid (building and validating
//! it costs O(N) — some 30 ms at 10,000 buses — for each of the ~1,500 bridge candidates there);
//! the tests compare it with [`candidate_grid`]'s error on every candidate. A candidate with
//! `s = 0` has a singular augmented Jacobian. When the base problem itself does not converge
//! without the limit driver (a converter held at a limit) or its Jacobian does not factor, every
//! candidate takes the exact path instead: its own grid, solved, and its own augmented Jacobian
//! factored (sparse above a dozen unknowns) for the same analytic derivatives.

use serde::Serialize;

use crate::equations::system::State;
use crate::equations::{Equation, Layout};
use crate::error::ValidationError;
use crate::graph::{Adjacency, Bridges};
use crate::model::{
    Bus, BusIx, BusKind, ControlledLine, Converter, DcdcMode, Grid, LineIx, Pfc, PfcMode, DEFAULT_N_H_MAX,
};
use crate::network::Network;
use crate::solution::failure::solve_error;
use crate::solve::sensitivity::Sensitivity;
use crate::solve::{solve_limited, Problem, SolveOptions, Start};
use crate::units::MAX_P_PU;
use crate::SolveError;

use super::{cell, csv_field, csv_num, text_table, worst_loading};

/// Right-hand sides per blocked tangent solve.
const BATCH: usize = 8;

/// The note of a candidate whose augmented Jacobian is singular.
const SINGULAR: &str = "singular augmented Jacobian: the line's flow does not respond to n_H";
/// The note of a candidate whose flow has no finite sensitivity.
const NO_RESPONSE: &str = "the line's flow does not respond to n_H";

/// Options of [`place`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlaceOptions {
    /// The flow shift to achieve on each candidate's line, MW (into the candidate's end).
    pub shift_mw: f64,
    /// Only these lines' ends (all lines when `None`).
    pub lines: Option<Vec<String>>,
}

impl Default for PlaceOptions {
    fn default() -> Self {
        PlaceOptions {
            shift_mw: 50.0,
            lines: None,
        }
    }
}

/// One candidate location: a PFC at one end of one line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// The line whose flow the candidate controls.
    pub line: String,
    /// The line end where it sits (its input bus).
    pub end: String,
    /// The new bus between `end` and the line (its output bus).
    pub new_bus: String,
    /// The line's power into the candidate's end at the base state, MW.
    pub p_line_mw: f64,
    /// `∂P_line/∂n_H` at the base state, MW per unit of `n_H` (None: not computable).
    pub dp_dn_mw: Option<f64>,
    /// `n_H` needed for the shift (linear estimate).
    pub n_h: Option<f64>,
    /// Converter rating for it, `|n/(1+n)|·|P₀ + D|`, MW.
    pub converter_mw: Option<f64>,
    /// Linear change of the total losses for the shift, MW.
    pub d_losses_mw: Option<f64>,
    /// Linear change of the base case's most loaded line's loading for the shift, % points.
    pub d_worst_loading_percent: Option<f64>,
    /// Why the candidate has no estimate (e.g. a radial line, whose flow no PFC changes).
    pub note: Option<String>,
}

/// The ranked candidates of [`place`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaceReport {
    /// Case name.
    pub case: String,
    /// The shift, MW.
    pub shift_mw: f64,
    /// Base losses, MW.
    pub losses_mw: f64,
    /// The base case's most loaded line.
    pub worst_line: Option<String>,
    /// Its loading, %.
    pub worst_loading_percent: Option<f64>,
    /// Candidates, smallest `|n_H|` needed first; those without an estimate last.
    pub candidates: Vec<Candidate>,
}

/// Why [`place`] could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlaceError {
    /// The base case does not solve.
    #[error("the base case does not solve: {0}")]
    Base(Box<SolveError>),
    /// The shift is not a finite number.
    #[error("--shift-mw must be a finite number, got {0}")]
    BadShift(f64),
    /// A line named in [`PlaceOptions::lines`] is not in the case.
    #[error("line \"{}\": no such line in the case", crate::error::esc(.0))]
    UnknownLine(String),
}

/// `base`, or `base2`, `base3`, … — the first that `taken` does not hold.
fn fresh_id(base: String, taken: impl Fn(&str) -> bool) -> String {
    let mut id = base.clone();
    let mut k = 2;
    while taken(&id) {
        id = format!("{base}{k}");
        k += 1;
    }
    id
}

/// The ids [`candidate_grid`] gives the new bus and the new PFC: `(bus, pfc)`.
fn candidate_ids(grid: &Grid, line: &str, end: &str) -> (String, String) {
    (
        fresh_id(format!("{end}-s"), |id| grid.bus_index(id).is_some()),
        fresh_id(format!("PFC@{line}:{end}"), |id| grid.pfc_index(id).is_some()),
    )
}

/// The grid with a PFC (in power mode at `p_target_mw`, `n_H` starting at 0) inserted at end
/// `end` of line `line`: a new bus `end-s` (or `end-s2`, … when taken) takes the line's end.
/// Returns the grid, the new PFC's id and the new bus's id. A PFC of the case that measures the
/// line at `end` measures it at the new bus.
///
/// ```
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let (g, pfc, bus) = hvdcflow::studies::place::candidate_grid(&grid, "A1-C2", "Bb-C2", 100.0).unwrap();
/// assert_eq!(bus, "Bb-C2-s");
/// assert_eq!(g.buses().len(), grid.buses().len() + 1);
/// assert!(g.pfc_index(&pfc).is_some());
/// ```
pub fn candidate_grid(
    grid: &Grid,
    line: &str,
    end: &str,
    p_target_mw: f64,
) -> Result<(Grid, String, String), ValidationError> {
    let (new_bus, pfc_id) = candidate_ids(grid, line, end);
    let base_kv = grid.bus_index(end).and_then(|k| grid.bus(k).base_voltage_kv);
    let mut parts = grid.parts().clone();
    parts.buses.push(Bus {
        id: new_bus.clone(),
        kind: BusKind::P { p_mw: 0.0 },
        base_voltage_kv: base_kv,
        in_service: true,
        v_min_pu: None,
        v_max_pu: None,
    });
    for l in parts.lines.iter_mut().filter(|l| l.id == line) {
        if l.from == end {
            l.from = new_bus.clone();
        } else if l.to == end {
            l.to = new_bus.clone();
        }
    }
    for p in parts.pfcs.iter_mut() {
        if let Some(c) = p.control.as_mut() {
            if c.line == line && c.at == end {
                c.at = new_bus.clone();
            }
        }
    }
    parts.pfcs.push(Pfc {
        id: pfc_id.clone(),
        input: end.to_string(),
        output: new_bus.clone(),
        mode: PfcMode::Power { p_target_mw },
        n_h: 0.0,
        control: Some(ControlledLine {
            line: line.to_string(),
            at: new_bus.clone(),
        }),
        n_h_max: DEFAULT_N_H_MAX,
        n_h_min: None,
        rating_mw: None,
        in_service: true,
    });
    let g = Grid::from_parts(parts)?;
    Ok((g, pfc_id, new_bus))
}

/// Ranks every line end (or those of [`PlaceOptions::lines`]) as a PFC location by the `n_H`
/// needed to shift that line's flow by [`PlaceOptions::shift_mw`]; see the module header for the
/// method. Candidates whose grid is invalid (a radial line: no PFC changes its flow) or whose
/// augmented Jacobian is singular are kept, last, with a note.
///
/// ```
/// use hvdcflow::studies::{place, PlaceOptions};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let r = place(&grid, &PlaceOptions::default(), &hvdcflow::SolveOptions::default()).unwrap();
/// assert_eq!(r.candidates.len(), 2 * grid.lines().len());
/// let best = &r.candidates[0];
/// assert!(best.n_h.unwrap().abs() < 0.01); // 50 MW for well under 1 % of series voltage
/// println!("{}", r.to_table());
/// ```
pub fn place(grid: &Grid, opts: &PlaceOptions, options: &SolveOptions) -> Result<PlaceReport, PlaceError> {
    place_with_progress(grid, opts, options, &|_| {})
}

/// As [`place`], calling `progress(done)` as candidates are done, with the number done so far (of
/// two per selected line in service; the last call has them all), so that a caller can show a
/// progress bar.
///
/// ```
/// use std::sync::atomic::{AtomicUsize, Ordering};
/// use hvdcflow::studies::place::{place_with_progress, PlaceOptions};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let last = AtomicUsize::new(0);
/// let r = place_with_progress(&grid, &PlaceOptions::default(), &hvdcflow::SolveOptions::default(), &|done| {
///     assert!(done >= last.load(Ordering::Relaxed));
///     last.store(done, Ordering::Relaxed);
/// })
/// .unwrap();
/// assert_eq!(last.load(Ordering::Relaxed), r.candidates.len());
/// ```
pub fn place_with_progress(
    grid: &Grid,
    opts: &PlaceOptions,
    options: &SolveOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<PlaceReport, PlaceError> {
    if !opts.shift_mw.is_finite() {
        return Err(PlaceError::BadShift(opts.shift_mw));
    }
    if let Some(ids) = &opts.lines {
        if let Some(bad) = ids.iter().find(|id| grid.line_index(id).is_none()) {
            return Err(PlaceError::UnknownLine(bad.clone()));
        }
    }
    let base = grid.solve(options).map_err(|e| PlaceError::Base(Box::new(e)))?;
    let worst = worst_loading(&base);
    let worst_k = worst.as_ref().and_then(|w| grid.line_index(&w.0));
    let s_base = grid.bases().power_mw;
    let d_pu = opts.shift_mw / s_base;
    // The candidates in report order (each line's from end, then its to end).
    let mut jobs = Vec::new();
    let mut candidates = Vec::new();
    for (k, line) in grid.lines().iter().enumerate() {
        if opts.lines.as_ref().is_some_and(|ids| !ids.contains(&line.id)) || !grid.line_active(LineIx(k)) {
            continue;
        }
        let r = &base.lines[k];
        let (from, to) = grid.line_ends(LineIx(k));
        for (end, other, p_into_line) in [(from, to, r.p_from_mw), (to, from, r.p_to_mw)] {
            let p0 = -p_into_line;
            jobs.push(Job {
                line: LineIx(k),
                end,
                other,
                p0_mw: p0,
            });
            candidates.push(Candidate {
                line: line.id.clone(),
                end: grid.bus(end).id.clone(),
                new_bus: String::new(),
                p_line_mw: p0,
                dp_dn_mw: None,
                n_h: None,
                converter_mw: None,
                d_losses_mw: None,
                d_worst_loading_percent: None,
                note: None,
            });
        }
    }
    let mut tally = Tally {
        results: vec![None; jobs.len()],
        done: 0,
    };
    let problem = Problem::from_network(Network::from_grid(grid));
    // The base state through the limit driver, as `grid.solve` has it: when it holds a converter
    // at a limit, the base is not the plain problem's, and every candidate takes the exact path.
    let mut ws = problem.workspace(options.solver);
    let limited = solve_limited(&problem, &mut ws, Start::Flat, options);
    let sensitivity = match &limited {
        Ok(l) if l.held.is_none() => Sensitivity::in_workspace(&problem, ws, &l.outcome.x).ok(),
        _ => None,
    };
    let out = match limited {
        Ok(l) => l.outcome,
        Err(s) => s.outcome,
    };
    match sensitivity {
        Some(sens) => {
            // Candidates whose grid would be invalid get their note; the rest are estimated on
            // the base factorization.
            let mut screen = Screen::new(grid);
            let mut valid = Vec::with_capacity(jobs.len());
            for (i, job) in jobs.iter().enumerate() {
                match screen.verdict(grid, job, s_base) {
                    Verdict::Valid => valid.push(i),
                    Verdict::Invalid(note) => tally.set(i, Err(note)),
                    Verdict::Exact => tally.set(i, exact(grid, job, worst_k, options)),
                }
            }
            if tally.done > 0 {
                progress(tally.done);
            }
            Engine::new(grid, sens, &out.x, worst_k).run(grid, &jobs, &valid, &mut tally, progress);
        }
        None => {
            // The base problem does not converge without the limit driver, or its Jacobian does
            // not factor: every candidate on its own grid.
            for (i, job) in jobs.iter().enumerate() {
                tally.set(i, exact(grid, job, worst_k, options));
                progress(tally.done);
            }
        }
    }
    progress(tally.done);
    for (c, r) in candidates.iter_mut().zip(tally.results) {
        match r.unwrap_or_else(|| Err(NO_RESPONSE.to_string())) {
            Ok(e) => {
                c.new_bus = e.new_bus;
                c.dp_dn_mw = Some(s_base * e.dp_dn).filter(|x| x.is_finite());
                let n = d_pu / e.dp_dn;
                c.n_h = Some(n).filter(|x| x.is_finite());
                c.converter_mw = c
                    .n_h
                    .map(|n| (n / (1.0 + n)).abs() * (c.p_line_mw + opts.shift_mw).abs())
                    .filter(|x| x.is_finite());
                c.d_losses_mw = Some(e.dloss_dp * d_pu * s_base + 0.0).filter(|x| x.is_finite());
                c.d_worst_loading_percent = e.dworst_dp.map(|d| d * d_pu + 0.0).filter(|x| x.is_finite());
                if c.n_h.is_none() {
                    c.note = Some(NO_RESPONSE.into());
                }
            }
            Err(note) => c.note = Some(note),
        }
    }
    candidates.sort_by(|a, b| match (a.n_h, b.n_h) {
        (Some(x), Some(y)) => x.abs().total_cmp(&y.abs()),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    Ok(PlaceReport {
        case: grid.name().to_string(),
        shift_mw: opts.shift_mw,
        losses_mw: base.losses_mw,
        worst_line: worst.as_ref().map(|w| w.0.clone()),
        worst_loading_percent: worst.map(|w| w.1),
        candidates,
    })
}

/// One candidate: line `line` at its end `end` (the other end `other`), its flow into `end`.
#[derive(Debug, Clone, Copy)]
struct Job {
    line: LineIx,
    end: BusIx,
    other: BusIx,
    p0_mw: f64,
}

/// The sensitivities of one candidate, per unit.
#[derive(Debug, Clone)]
struct Estimate {
    new_bus: String,
    /// `s = ∂P/∂n_H` (= 1 / (dn/dP*)), pu.
    dp_dn: f64,
    /// `d losses / dP*`, pu per pu.
    dloss_dp: f64,
    /// `d loading / dP*` of the base case's most loaded line, % per pu.
    dworst_dp: Option<f64>,
}

/// Every candidate's result as it is done, and how many are.
struct Tally {
    results: Vec<Option<Result<Estimate, String>>>,
    done: usize,
}

impl Tally {
    fn set(&mut self, i: usize, r: Result<Estimate, String>) {
        if self.results[i].is_none() {
            self.done += 1;
        }
        self.results[i] = Some(r);
    }
}

/// What the topology says of a candidate's grid.
enum Verdict {
    /// It validates: estimate it on the base factorization.
    Valid,
    /// It fails validation with this message.
    Invalid(String),
    /// Not decided here: build and validate it ([`exact`]).
    Exact,
}

/// The base grid's topology as the validation of a candidate's grid sees it
/// ([`crate::model::validate`]'s topology checks, for the one change a candidate makes).
///
/// The candidate splits its line `L`'s end from `X` to `X-s` and ties `X` to `X-s` by a PFC in
/// power mode, whose ratio is unknown. The converters, their groups and islands stay valid; in
/// the graph of lines and known-ratio converters, `X-s` hangs on `L` only. If `L` is not a bridge
/// of that graph, `L`'s level set stays one set (with `X-s`) and no section floats; if it is, the
/// set splits into `X`'s side and `O`'s side with `X-s`, and a side without a slack or droop bus
/// is a floating section (both sides cannot lack one: the base set has one). A line that an
/// active PFC in power or current mode controls is then controlled twice. Nothing else changes:
/// every bridge of the full graph (lines and all converters) stays a bridge with the same sides
/// plus the P bus `X-s`, so the base's controllability checks still pass.
struct Screen {
    /// Bridges of the graph of lines and known-ratio converters in the solve, with the slack and
    /// droop buses counted.
    bridges: Bridges,
    /// The PFCs in the solve (index, input, output), in case order.
    pfc_ties: Vec<(usize, usize, usize)>,
    /// The DC/DC converters in the solve, likewise.
    dcdc_ties: Vec<(usize, usize, usize)>,
    /// The active PFC in power or current mode that controls each line, if any.
    controller: Vec<Option<usize>>,
    /// Scratch: the buses of a part.
    mark: Vec<bool>,
}

impl Screen {
    fn new(grid: &Grid) -> Screen {
        let n = grid.buses().len();
        let mut ends: Vec<Option<(usize, usize)>> = grid
            .line_ixs()
            .map(|l| {
                grid.line_active(l).then(|| {
                    let (a, b) = grid.line_ends(l);
                    (a.0, b.0)
                })
            })
            .collect();
        let mut pfc_ties = Vec::new();
        let mut controller = vec![None; grid.lines().len()];
        for p in grid.pfc_ixs() {
            if !grid.pfc_active(p) {
                continue;
            }
            let (i, o) = grid.pfc_terminals(p);
            pfc_ties.push((p.0, i.0, o.0));
            if grid.pfc(p).mode.is_controlling() {
                if let Some((line, _)) = grid.pfc_control(p) {
                    controller[line.0] = Some(p.0);
                }
            } else {
                ends.push(Some((i.0, o.0)));
            }
        }
        let mut dcdc_ties = Vec::new();
        for d in grid.dcdc_ixs() {
            if !grid.dcdc_active(d) {
                continue;
            }
            let (i, o) = grid.dcdc_terminals(d);
            dcdc_ties.push((d.0, i.0, o.0));
            if grid.dcdc(d).mode == DcdcMode::Fixed {
                ends.push(Some((i.0, o.0)));
            }
        }
        let bridges = Bridges::new(&Adjacency::new(n, &ends), grid.lines().len(), |b| {
            !matches!(grid.buses()[b].kind, BusKind::P { .. })
        });
        Screen {
            bridges,
            pfc_ties,
            dcdc_ties,
            controller,
            mark: vec![false; n],
        }
    }

    /// Whether the grid of candidate `job` validates, and if not, its validation message.
    fn verdict(&mut self, grid: &Grid, job: &Job, s_base: f64) -> Verdict {
        // The new PFC's target is the line's flow: a value the field checks would reject is
        // left to the real validation.
        let p_pu = job.p0_mw / s_base;
        if !(p_pu.is_finite() && p_pu.abs() <= MAX_P_PU) {
            return Verdict::Exact;
        }
        let line = grid.line(job.line);
        if let Some((child, below)) = self.bridges.split(job.line.0) {
            let total = self.bridges.marked_in_part(child);
            let x_inside = job.end.0 == child;
            let (refs_x, refs_o) = if x_inside {
                (below, total - below)
            } else {
                (total - below, below)
            };
            if refs_x == 0 || refs_o == 0 {
                // The floating part: X's side, or O's side with X-s.
                let x_part = refs_x == 0;
                let members = self.bridges.side(child, x_inside == x_part);
                let (new_bus, pfc_id) = candidate_ids(grid, &line.id, &grid.bus(job.end).id);
                for &b in &members {
                    self.mark[b] = true;
                }
                let crosses = |mark: &[bool], &(_, i, o): &(usize, usize, usize)| mark[i] != mark[o];
                let mut pfcs: Vec<String> = self
                    .pfc_ties
                    .iter()
                    .filter(|t| crosses(&self.mark, t))
                    .map(|t| grid.pfcs()[t.0].id.clone())
                    .collect();
                // The candidate's own PFC ties X to X-s: always across.
                pfcs.push(pfc_id);
                let dcdcs: Vec<String> = self
                    .dcdc_ties
                    .iter()
                    .filter(|t| crosses(&self.mark, t))
                    .map(|t| grid.dcdcs()[t.0].id.clone())
                    .collect();
                let mut buses: Vec<String> = members.iter().map(|&b| grid.buses()[b].id.clone()).collect();
                if !x_part {
                    buses.push(new_bus);
                }
                for &b in &members {
                    self.mark[b] = false;
                }
                return Verdict::Invalid(ValidationError::FloatingSection { buses, pfcs, dcdcs }.to_string());
            }
        }
        if let Some(p) = self.controller[job.line.0] {
            let (_, pfc_id) = candidate_ids(grid, &line.id, &grid.bus(job.end).id);
            return Verdict::Invalid(
                ValidationError::LineControlledTwice {
                    line: line.id.clone(),
                    a: grid.pfcs()[p].id.clone(),
                    b: pfc_id,
                }
                .to_string(),
            );
        }
        Verdict::Valid
    }
}

/// `∂V_b/∂x` as `(column, value)` pairs, the solver's chain rule ([`crate::equations::System`]'s
/// Jacobian): `m_b` on the group root's voltage, `±V_b/(1 + n_e)` on each ratio on the path.
fn voltage_gradient(layout: &Layout, st: &State, b: usize, mut f: impl FnMut(usize, f64)) {
    if let Some(j) = layout.groups[layout.group_of[b]].voltage_unknown {
        f(j, st.m[b]);
    }
    for rp in layout.ratios_on_path(BusIx(b)) {
        f(rp.column, rp.exponent * st.v[b] / st.t[rp.slot]);
    }
}

/// The sign of `x`, 0 at 0 (the derivative of `|x|` as a central difference sees it).
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `∂ loss_l / ∂V_a` of a line at its end `a` (other end `b`): `2g (V_a − V_b) + g_sh V_a`.
fn loss_gradient(g: f64, g_sh: f64, v_a: f64, v_b: f64) -> f64 {
    2.0 * g * (v_a - v_b) + g_sh * v_a
}

/// The sensitivities of every valid candidate on the base problem's factorization (see the module
/// header).
struct Engine<'p> {
    sens: Sensitivity<'p>,
    st: State,
    /// The balance row of each group, if it has one.
    balance_row: Vec<Option<usize>>,
    /// `(row, sign)` of the throughput rows each bus enters: `thr[thr_ptr[b]..thr_ptr[b + 1]]`.
    thr_ptr: Vec<usize>,
    thr: Vec<(usize, f64)>,
    /// `λ = J⁻ᵀ ∇ₓ losses`.
    lambda: Vec<f64>,
    /// The base case's most loaded line, `ω = ∂ loading/∂V_from`, and `μ = J⁻ᵀ ∇ₓ loading`.
    worst: Option<(LineIx, f64, Vec<f64>)>,
}

impl<'p> Engine<'p> {
    fn new(grid: &Grid, mut sens: Sensitivity<'p>, x: &[f64], worst_k: Option<LineIx>) -> Engine<'p> {
        let problem = sens.problem();
        let (net, layout, m) = (problem.network(), problem.layout(), problem.dim());
        let st = problem.state_at(x);
        let mut balance_row = vec![None; layout.groups.len()];
        let mut thr_row = vec![None; net.dcdcs.len()];
        for (r, eq) in layout.equations.iter().enumerate() {
            match *eq {
                Equation::Balance(g) => balance_row[g] = Some(r),
                Equation::Throughput(d) => thr_row[d.0] = Some(r),
                // A problem with a converter held at its rating takes the exact path.
                Equation::Control(_) | Equation::Rating(_) => {}
            }
        }
        let mut thr_ptr = vec![0usize; net.n_bus() + 1];
        for (d, row) in thr_row.iter().enumerate() {
            if row.is_some() {
                for b in &layout.beyond[d] {
                    thr_ptr[b.0 + 1] += 1;
                }
            }
        }
        for b in 0..net.n_bus() {
            thr_ptr[b + 1] += thr_ptr[b];
        }
        let mut fill = thr_ptr.clone();
        let mut thr = vec![(0usize, 0.0f64); thr_ptr[net.n_bus()]];
        for (d, row) in thr_row.iter().enumerate() {
            if let Some(r) = *row {
                for b in &layout.beyond[d] {
                    thr[fill[b.0]] = (r, layout.throughput_sign[d]);
                    fill[b.0] += 1;
                }
            }
        }
        // The gradients of the losses and of the worst line's loading, and their adjoints.
        let worst = worst_k.and_then(|k| {
            let l = &net.lines[k.0];
            let rating = grid.line(k).rated_current_ka?;
            let i = l.series_current(st.v[l.from.0], st.v[l.to.0]);
            let omega = sign(i) * 100.0 * l.g_series_pu * net.current_pu_to_ka(k, 1.0) / rating;
            Some((k, omega))
        });
        let cols = if worst.is_some() { 2 } else { 1 };
        let mut rhs = vec![0.0; cols * m];
        let mut phi = vec![0.0; net.n_bus()];
        for l in &net.lines {
            let (vf, vt) = (st.v[l.from.0], st.v[l.to.0]);
            phi[l.from.0] += loss_gradient(l.g_series_pu, l.g_shunt_pu, vf, vt);
            phi[l.to.0] += loss_gradient(l.g_series_pu, l.g_shunt_pu, vt, vf);
        }
        for (b, &p) in phi.iter().enumerate() {
            if p != 0.0 {
                voltage_gradient(layout, &st, b, |j, a| rhs[j] += p * a);
            }
        }
        if let Some((k, omega)) = worst {
            let l = &net.lines[k.0];
            let w = &mut rhs[m..];
            voltage_gradient(layout, &st, l.from.0, |j, a| w[j] += omega * a);
            voltage_gradient(layout, &st, l.to.0, |j, a| w[j] -= omega * a);
        }
        sens.adjoint_many(&mut rhs, cols);
        let mu = rhs.split_off(m);
        Engine {
            sens,
            st,
            balance_row,
            thr_ptr,
            thr,
            lambda: rhs,
            worst: worst.map(|(k, omega)| (k, omega, mu)),
        }
    }

    /// `e_b = ∂F/∂P_b` as `(row, value)` pairs: the balance of `b`'s group, and the throughput of
    /// every DC/DC converter in power mode with `b` beyond it (times its sign).
    fn injection(&self, b: usize, mut f: impl FnMut(usize, f64)) {
        let layout = self.sens.problem().layout();
        if let Some(r) = self.balance_row[layout.group_of[b]] {
            f(r, 1.0);
        }
        for &(r, sign) in &self.thr[self.thr_ptr[b]..self.thr_ptr[b + 1]] {
            f(r, sign);
        }
    }

    /// `e_bᵀ y`.
    fn injection_dot(&self, b: usize, y: &[f64]) -> f64 {
        let mut s = 0.0;
        self.injection(b, |r, a| s += a * y[r]);
        s
    }

    /// `u_bᵀ z`.
    fn voltage_dot(&self, b: usize, z: &[f64]) -> f64 {
        let mut s = 0.0;
        voltage_gradient(self.sens.problem().layout(), &self.st, b, |j, a| s += a * z[j]);
        s
    }

    /// Estimates the candidates `valid` (indices into `jobs`): one tangent per bus that ends one of
    /// their lines, in batches, each line's two candidates as soon as both its ends are solved.
    fn run(
        &mut self,
        grid: &Grid,
        jobs: &[Job],
        valid: &[usize],
        tally: &mut Tally,
        progress: &(dyn Fn(usize) + Sync),
    ) {
        let problem = self.sens.problem();
        let (net, m) = (problem.network(), problem.dim());
        let nl = net.lines.len();
        // The valid candidates of each line, at its from (0) and to (1) end.
        let mut at_line: Vec<[Option<usize>; 2]> = vec![[None; 2]; nl];
        for &i in valid {
            let j = &jobs[i];
            let side = usize::from(net.lines[j.line.0].from != j.end);
            at_line[j.line.0][side] = Some(i);
        }
        // Ends still to solve of each line with a valid candidate.
        let mut pending = vec![0u8; nl];
        let mut wanted = vec![false; net.n_bus()];
        for (l, c) in at_line.iter().enumerate() {
            if c.iter().any(Option::is_some) {
                pending[l] = 2;
                wanted[net.lines[l].from.0] = true;
                wanted[net.lines[l].to.0] = true;
            }
        }
        let buses: Vec<usize> = (0..net.n_bus()).filter(|&b| wanted[b]).collect();
        // K_ij = u_iᵀ J⁻¹ e_j of each line, i, j ∈ {from: 0, to: 1}, at [i + 2j].
        let mut block = vec![[0.0f64; 4]; nl];
        let mut z = vec![0.0; m * BATCH.min(buses.len().max(1))];
        for chunk in buses.chunks(BATCH) {
            let cols = chunk.len();
            let zs = &mut z[..m * cols];
            zs.fill(0.0);
            let mut any = false;
            for (c, &b) in chunk.iter().enumerate() {
                self.injection(b, |r, a| {
                    zs[c * m + r] += a;
                    any = true;
                });
            }
            if any {
                self.sens.tangent_many(zs, cols);
            }
            for (c, &b) in chunk.iter().enumerate() {
                let zc = &zs[c * m..(c + 1) * m];
                for &l in problem.lines_at(BusIx(b)) {
                    let line = &net.lines[l.0];
                    if pending[l.0] == 0 || line.from == line.to {
                        continue;
                    }
                    let j = usize::from(line.from.0 != b);
                    block[l.0][2 * j] = self.voltage_dot(line.from.0, zc);
                    block[l.0][1 + 2 * j] = self.voltage_dot(line.to.0, zc);
                    pending[l.0] -= 1;
                    if pending[l.0] == 0 {
                        for (side, i) in at_line[l.0].iter().enumerate() {
                            if let Some(i) = *i {
                                tally.set(i, self.estimate(grid, &jobs[i], side, &block[l.0]));
                            }
                        }
                    }
                }
            }
            progress(tally.done);
        }
    }

    /// The estimate of candidate `job` at end `sx` (0: from, 1: to) of its line, from the line's
    /// block `K` (see [`Engine::run`]).
    fn estimate(&self, grid: &Grid, job: &Job, sx: usize, k: &[f64; 4]) -> Result<Estimate, String> {
        let net = self.sens.problem().network();
        let line = &net.lines[job.line.0];
        let (x, o, so) = (job.end.0, job.other.0, 1 - sx);
        let kij = |i: usize, j: usize| k[i + 2 * j];
        let (vx, vo) = (self.st.v[x], self.st.v[o]);
        let (g, g_sh) = (line.g_series_pu, line.g_shunt_pu);
        // d = V_X (a_X e_X + a_O e_O), w = h_X u_X + h_O u_O, c = h_X V_X.
        let a_x = (2.0 * vx - vo) * g + vx * g_sh;
        let a_o = -vo * g;
        let (h_x, h_o) = line.controlled_gradient(vx, vo, false);
        let q = h_x * (a_x * kij(sx, sx) + a_o * kij(sx, so)) + h_o * (a_x * kij(so, sx) + a_o * kij(so, so));
        let s = vx * (h_x - q);
        if s == 0.0 {
            return Err(SINGULAR.into());
        }
        if !s.is_finite() {
            return Err(NO_RESPONSE.into());
        }
        // df/dP* = (∂f/∂n − λᵀd) / s.
        let lambda_d = |y: &[f64]| vx * (a_x * self.injection_dot(x, y) + a_o * self.injection_dot(o, y));
        let dloss_dn = vx * loss_gradient(g, g_sh, vx, vo);
        let dloss_dp = (dloss_dn - lambda_d(&self.lambda)) / s;
        let dworst_dp = self.worst.as_ref().map(|(k, omega, mu)| {
            let explicit = match (*k == job.line, sx) {
                (true, 0) => omega * vx,
                (true, _) => -omega * vx,
                (false, _) => 0.0,
            };
            (explicit - lambda_d(mu)) / s
        });
        let (new_bus, _) = candidate_ids(grid, &grid.line(job.line).id, &grid.bus(job.end).id);
        Ok(Estimate {
            new_bus,
            dp_dn: s,
            dloss_dp,
            dworst_dp,
        })
    }
}

/// The exact path for one candidate: its own grid (validated), solved, and its own augmented
/// Jacobian factored; `dy/dP* = J_aug⁻¹ e_c` and the same analytic derivatives of the losses and
/// the loading along it. Used only when the base problem cannot carry the sensitivities.
fn exact(
    grid: &Grid,
    job: &Job,
    worst_k: Option<LineIx>,
    options: &SolveOptions,
) -> Result<Estimate, String> {
    let line = &grid.line(job.line).id;
    let (g, pfc_id, new_bus) =
        candidate_grid(grid, line, &grid.bus(job.end).id, job.p0_mw).map_err(|e| e.to_string())?;
    let e = g.pfc_index(&pfc_id).ok_or("candidate PFC missing")?;
    let problem = Problem::from_network(Network::from_grid(&g));
    let out = problem.solve(options);
    if let Some(err) = solve_error(&g, &problem, &out) {
        return Err(format!("the candidate's base state does not solve: {err}"));
    }
    let layout = problem.layout();
    let col = problem
        .ratio_column(Converter::Pfc(e))
        .ok_or("candidate PFC has no ratio unknown")?;
    let row = layout
        .equations
        .iter()
        .position(|q| *q == Equation::Control(e))
        .ok_or("candidate PFC has no control equation")?;
    let mut sens = Sensitivity::new(&problem, &out.x).map_err(|_| SINGULAR.to_string())?;
    let mut t = vec![0.0; problem.dim()];
    t[row] = 1.0;
    sens.tangent(&mut t);
    let dn_dp = t[col];
    if !dn_dp.is_finite() || dn_dp == 0.0 {
        return Err(NO_RESPONSE.into());
    }
    let net = problem.network();
    let st = problem.state_at(&out.x);
    let dv: Vec<f64> = (0..net.n_bus())
        .map(|b| {
            let mut s = 0.0;
            voltage_gradient(layout, &st, b, |j, a| s += a * t[j]);
            s
        })
        .collect();
    let dloss_dp = net
        .lines
        .iter()
        .map(|l| {
            let (f, to) = (l.from.0, l.to.0);
            let (vf, vt) = (st.v[f], st.v[to]);
            loss_gradient(l.g_series_pu, l.g_shunt_pu, vf, vt) * dv[f]
                + loss_gradient(l.g_series_pu, l.g_shunt_pu, vt, vf) * dv[to]
        })
        .sum();
    let dworst_dp = worst_k.and_then(|k| {
        let l = &net.lines[k.0];
        let rating = g.line(k).rated_current_ka?;
        let i = l.series_current(st.v[l.from.0], st.v[l.to.0]);
        let omega = sign(i) * 100.0 * l.g_series_pu * net.current_pu_to_ka(k, 1.0) / rating;
        Some(omega * (dv[l.from.0] - dv[l.to.0]))
    });
    Ok(Estimate {
        new_bus,
        dp_dn: 1.0 / dn_dp,
        dloss_dp,
        dworst_dp,
    })
}

/// `s` cut to `n` characters, with `...` when cut.
fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}...", s.chars().take(n).collect::<String>())
    }
}

impl PlaceReport {
    /// An aligned text table, ranked.
    pub fn to_table(&self) -> String {
        let header: Vec<String> = [
            "rank",
            "line",
            "end",
            "P line (MW)",
            "dP/dn_H (MW)",
            "n_H needed",
            "converter (MW)",
            "d losses (MW)",
            "d worst (%)",
            "note (in full in CSV/JSON)",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let rows: Vec<Vec<String>> = self
            .candidates
            .iter()
            .enumerate()
            .map(|(i, c)| {
                vec![
                    (i + 1).to_string(),
                    crate::error::esc(&c.line),
                    crate::error::esc(&c.end),
                    cell(Some(c.p_line_mw), 3),
                    cell(c.dp_dn_mw, 1),
                    cell(c.n_h, 7),
                    cell(c.converter_mw, 4),
                    cell(c.d_losses_mw, 4),
                    cell(c.d_worst_loading_percent, 3),
                    crate::error::esc(&truncate(c.note.as_deref().unwrap_or(""), 90)),
                ]
            })
            .collect();
        let mut out = format!(
            "{}: PFC locations ranked by the n_H needed to shift a line's flow by {} MW (into the PFC's end)\n\
             base losses {:.4} MW; most loaded line {} at {} %\n\n",
            crate::error::esc(&self.case),
            self.shift_mw,
            self.losses_mw,
            crate::error::esc(self.worst_line.as_deref().unwrap_or("-")),
            cell(self.worst_loading_percent, 1),
        );
        out.push_str(&text_table(&header, &rows));
        out
    }

    /// One plain CSV table, one row per candidate in rank order.
    pub fn to_csv(&self) -> String {
        let mut out = String::from(
            "rank,line,end,new_bus,p_line_mw,dp_dn_mw,n_h,converter_mw,d_losses_mw,d_worst_loading_percent,note\n",
        );
        for (i, c) in self.candidates.iter().enumerate() {
            let row = [
                (i + 1).to_string(),
                csv_field(&c.line),
                csv_field(&c.end),
                csv_field(&c.new_bus),
                csv_num(Some(c.p_line_mw)),
                csv_num(c.dp_dn_mw),
                csv_num(c.n_h),
                csv_num(c.converter_mw),
                csv_num(c.d_losses_mw),
                csv_num(c.d_worst_loading_percent),
                csv_field(c.note.as_deref().unwrap_or("")),
            ];
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }

    /// One JSON document.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}
