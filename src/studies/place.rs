//! Candidate PFC locations ranked by the `n_H` they need to shift a line's flow, from the
//! sensitivity of the solved state (implicit function theorem on the augmented Jacobian).
//!
//! # Method
//!
//! A candidate sits at one end `X` of a line, as the case's own `Bb-B4`/`Bb-B4s` pair does: a
//! new bus `X-s` takes the line's end, and a PFC with input `X` and output `X-s` joins them. At
//! `n_H = 0` the new grid has the base state. With the candidate in power mode at the line's
//! present flow `P₀` (into `X-s`), the Newton system `G(y, P*) = 0` with `y = (x, n_H)` is the
//! fixed-mode system `F(x, n) = 0` augmented by the control row `−P_line(x, n) − P* = 0`, and
//! the implicit function theorem gives, exactly and analytically (no finite difference of `F`):
//!
//! ```text
//! dy/dP* = J_aug⁻¹ · e_c          (J_aug = ∂G/∂y at the solved state, e_c the control row)
//! dn/dP* = (J_aug⁻¹ e_c)_n        ∂P_line/∂n_H = 1 / (dn/dP*)
//! ```
//!
//! which by block elimination equals `∇P·dx/dn + ∂P/∂n` with `dx/dn = −J⁻¹ ∂F/∂n` of the
//! fixed-mode system. A shift of `D` MW then needs `n_H ≈ (D / S_base) · dn/dP*`; its converter
//! rating is `|n/(1+n)| · |P₀ + D|` (`|ΔV·I|`). The linear effect of the shift on the losses and
//! on the base case's most loaded line is the derivative along the tangent `dy/dP*`, taken as a
//! central difference of the explicit functions `losses(V(y))` and `loading(V(y))` (the
//! voltages follow from `y` without solving anything). The other PFCs keep their modes (a power
//! PFC holds its target).

use serde::Serialize;

use crate::equations::Equation;
use crate::model::{Bus, BusKind, ControlledLine, Grid, LineIx, Pfc, PfcMode, DEFAULT_N_H_MAX};
use crate::network::{Network, Tying};
use crate::solution::failure::solve_error;
use crate::solve::{Problem, SolveOptions};
use crate::{SolveError, ValidationError};

use super::{cell, csv_field, csv_num, text_table, worst_loading};

/// Largest grid [`place`] accepts: each candidate factors a dense `m × m` Jacobian.
pub const MAX_PLACE_BUSES: usize = 2000;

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
pub enum PlaceError {
    /// The base case does not solve.
    #[error("the base case does not solve: {0}")]
    Base(SolveError),
    /// The shift is not a finite number.
    #[error("--shift-mw must be a finite number, got {0}")]
    BadShift(f64),
    /// The grid is too large for the dense augmented Jacobian of each candidate.
    #[error(
        "{0} buses: place uses a dense Jacobian per candidate and accepts at most {MAX_PLACE_BUSES} buses"
    )]
    TooLarge(usize),
    /// A line named in [`PlaceOptions::lines`] is not in the case.
    #[error("line \"{}\": no such line in the case", crate::error::esc(.0))]
    UnknownLine(String),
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
    let unique = |base: &str, taken: &dyn Fn(&str) -> bool| {
        let mut id = base.to_string();
        let mut k = 2;
        while taken(&id) {
            id = format!("{base}{k}");
            k += 1;
        }
        id
    };
    let new_bus = unique(&format!("{end}-s"), &|id| grid.bus_index(id).is_some());
    let pfc_id = unique(&format!("PFC@{line}:{end}"), &|id| grid.pfc_index(id).is_some());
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

/// Bus voltages (pu) of `problem` at the unknowns `y`, as the solver forms them.
fn voltages(problem: &Problem, y: &[f64]) -> Vec<f64> {
    let net = problem.network();
    let layout = problem.layout();
    let t: Vec<f64> = net
        .converters()
        .enumerate()
        .map(|(e, (_, _, _, tying))| {
            1.0 + match tying {
                Tying::Out => 0.0,
                Tying::Known(n) => n,
                Tying::Unknown { .. } => layout.ratio_unknown[e].map_or(0.0, |j| y[j]),
            }
        })
        .collect();
    let mut m = vec![1.0; net.n_bus()];
    let mut v = vec![0.0; net.n_bus()];
    for g in &layout.groups {
        let root = g
            .fixed_v_pu
            .unwrap_or_else(|| g.voltage_unknown.map_or(1.0, |j| y[j]));
        for &b in &layout.order[g.start..g.end] {
            m[b.0] = match layout.parent[b.0] {
                None => 1.0,
                Some(tie) if tie.exponent > 0.0 => m[tie.parent.0] * t[tie.slot],
                Some(tie) => m[tie.parent.0] / t[tie.slot],
            };
            v[b.0] = root * m[b.0];
        }
    }
    v
}

/// Total line losses, pu, at voltages `v`.
fn losses(net: &Network, v: &[f64]) -> f64 {
    net.lines
        .iter()
        .map(|l| l.p_into(v[l.from.0], v[l.to.0]) + l.p_into(v[l.to.0], v[l.from.0]))
        .sum()
}

/// Loading (%) of line `k` of `grid` at voltages `v`, as the report computes it.
fn loading(grid: &Grid, net: &Network, k: usize, v: &[f64]) -> Option<f64> {
    let l = &net.lines[k];
    let rating = grid.lines()[k].rated_current_ka?;
    let i_ka = net.current_pu_to_ka(LineIx(k), l.series_current(v[l.from.0], v[l.to.0]));
    Some(i_ka.abs() / rating * 100.0)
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
    if !opts.shift_mw.is_finite() {
        return Err(PlaceError::BadShift(opts.shift_mw));
    }
    if grid.buses().len() > MAX_PLACE_BUSES {
        return Err(PlaceError::TooLarge(grid.buses().len()));
    }
    if let Some(ids) = &opts.lines {
        if let Some(bad) = ids.iter().find(|id| grid.line_index(id).is_none()) {
            return Err(PlaceError::UnknownLine(bad.clone()));
        }
    }
    let base = grid.solve(options).map_err(PlaceError::Base)?;
    let worst = worst_loading(&base);
    let worst_k = worst.as_ref().and_then(|w| grid.line_index(&w.0)).map(|l| l.0);
    let s_base = grid.bases().power_mw;
    let d_pu = opts.shift_mw / s_base;
    let mut candidates = Vec::new();
    for (k, line) in grid.lines().iter().enumerate() {
        if opts.lines.as_ref().is_some_and(|ids| !ids.contains(&line.id)) || !grid.line_active(LineIx(k)) {
            continue;
        }
        let r = &base.lines[k];
        for (end, p_into_line) in [(&line.from, r.p_from_mw), (&line.to, r.p_to_mw)] {
            let p0 = -p_into_line;
            let mut c = Candidate {
                line: line.id.clone(),
                end: end.clone(),
                new_bus: String::new(),
                p_line_mw: p0,
                dp_dn_mw: None,
                n_h: None,
                converter_mw: None,
                d_losses_mw: None,
                d_worst_loading_percent: None,
                note: None,
            };
            match estimate(grid, &line.id, end, p0, worst_k, options) {
                Ok(e) => {
                    c.new_bus = e.new_bus;
                    c.dp_dn_mw = Some(s_base / e.dn_dp).filter(|x| x.is_finite());
                    let n = e.dn_dp * d_pu;
                    c.n_h = Some(n).filter(|x| x.is_finite());
                    c.converter_mw = c
                        .n_h
                        .map(|n| (n / (1.0 + n)).abs() * (p0 + opts.shift_mw).abs())
                        .filter(|x| x.is_finite());
                    c.d_losses_mw = Some(e.dloss_dp * d_pu * s_base).filter(|x| x.is_finite());
                    c.d_worst_loading_percent = e.dworst_dp.map(|d| d * d_pu).filter(|x| x.is_finite());
                    if c.n_h.is_none() {
                        c.note = Some("the line's flow does not respond to n_H".into());
                    }
                }
                Err(note) => c.note = Some(note),
            }
            candidates.push(c);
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

/// The sensitivities of one candidate, per pu of target shift.
struct Estimate {
    new_bus: String,
    dn_dp: f64,
    dloss_dp: f64,
    dworst_dp: Option<f64>,
}

fn estimate(
    grid: &Grid,
    line: &str,
    end: &str,
    p0_mw: f64,
    worst_k: Option<usize>,
    options: &SolveOptions,
) -> Result<Estimate, String> {
    let (g, pfc_id, new_bus) = candidate_grid(grid, line, end, p0_mw).map_err(|e| e.to_string())?;
    let e = g.pfc_index(&pfc_id).ok_or("candidate PFC missing")?;
    let problem = Problem::from_network(Network::from_grid(&g));
    let out = problem.solve(options);
    if let Some(err) = solve_error(&g, &problem, &out) {
        return Err(format!("the candidate's base state does not solve: {err}"));
    }
    let y = out.x.clone();
    let layout = problem.layout();
    let col = problem
        .ratio_column(crate::model::Converter::Pfc(e))
        .ok_or("candidate PFC has no ratio unknown")?;
    let row = layout
        .equations
        .iter()
        .position(|q| *q == Equation::Control(e))
        .ok_or("candidate PFC has no control equation")?;
    let jac = problem.jacobian(&y).map_err(|e| e.to_string())?;
    let mut rhs = nalgebra::DVector::zeros(y.len());
    rhs[row] = 1.0;
    let tangent = jac
        .lu()
        .solve(&rhs)
        .ok_or("singular augmented Jacobian: the line's flow does not respond to n_H")?;
    let dn_dp = tangent[col];
    if !dn_dp.is_finite() || dn_dp == 0.0 {
        return Err("the line's flow does not respond to n_H".into());
    }
    // Central differences of the explicit functions along the tangent.
    let scale = tangent.iter().fold(0.0f64, |a, &t| a.max(t.abs()));
    let h = if scale > 0.0 { 1e-6 / scale } else { 1e-6 };
    let along = |s: f64| -> Vec<f64> { y.iter().zip(tangent.iter()).map(|(a, t)| a + s * t).collect() };
    let (vp, vm) = (voltages(&problem, &along(h)), voltages(&problem, &along(-h)));
    let net = problem.network();
    let dloss_dp = (losses(net, &vp) - losses(net, &vm)) / (2.0 * h);
    let dworst_dp = worst_k.and_then(|k| {
        let (a, b) = (loading(&g, net, k, &vp)?, loading(&g, net, k, &vm)?);
        Some((a - b) / (2.0 * h))
    });
    Ok(Estimate {
        new_bus,
        dn_dp,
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
