//! A set-point sweep of one PFC: its power target (pu or MW), its current target or a fixed
//! `n_H`, over a range, every point solved through one [`Prepared`] grid (set-points applied in
//! place, warm-started from the last point, limits held by the solve layer).

use std::ops::Range;

use serde::Serialize;

use crate::error::ElementKind;
use crate::model::ids::PfcIx;
use crate::model::{Grid, Limit, PfcOverride, PfcSetting};
use crate::solution::{PowerFlow, Prepared};
use crate::solve::{Power, SetPoint, SolveOptions};
use crate::ValidationError;

use super::{cell, csv_field, slack_mw, solve_in_chunks, text_table, violation_count, worst_loading};
use crate::render::columns::Value;

/// Largest number of points of one sweep.
pub const MAX_SWEEP_POINTS: usize = 1_000_000;

/// Largest `points × lines` of one sweep (the line loadings it keeps).
pub const MAX_SWEEP_CELLS: usize = 50_000_000;

/// What a sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepQuantity {
    /// The power target (PFC in power mode), pu.
    PPu,
    /// The power target (PFC in power mode), MW.
    PMw,
    /// A fixed ratio `n_H` (PFC in fixed mode).
    NH,
    /// The current target (PFC in current mode), kA per circuit, out of the line into its `at` end.
    IKa,
}

impl SweepQuantity {
    /// The keyword of the CLI's `--quantity`: `p_pu`, `p_mw`, `n_h`.
    pub fn keyword(self) -> &'static str {
        match self {
            SweepQuantity::PPu => "p_pu",
            SweepQuantity::PMw => "p_mw",
            SweepQuantity::NH => "n_h",
            SweepQuantity::IKa => "i_ka",
        }
    }
}

impl std::str::FromStr for SweepQuantity {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "p_pu" => Ok(SweepQuantity::PPu),
            "p_mw" => Ok(SweepQuantity::PMw),
            "n_h" => Ok(SweepQuantity::NH),
            "i_ka" => Ok(SweepQuantity::IKa),
            _ => Err(format!(
                "`{}` is not a sweep quantity (p_pu, p_mw, i_ka or n_h)",
                crate::error::esc(s)
            )),
        }
    }
}

/// What to sweep: one PFC, one quantity, `steps` evenly spaced values from `from` to `to`
/// (both included; one point at `from` when `steps` is 1).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// PFC id.
    pub pfc: String,
    /// The quantity varied.
    pub quantity: SweepQuantity,
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of points, 1..=[`MAX_SWEEP_POINTS`].
    pub steps: usize,
}

impl SweepSpec {
    /// The values of the sweep, in order.
    pub fn values(&self) -> Vec<f64> {
        if self.steps <= 1 {
            return vec![self.from];
        }
        let last = (self.steps - 1) as f64;
        (0..self.steps)
            .map(|k| {
                // Weighted form: exact at both ends, and 0.3..0.7 in 5 steps gives 0.4, not
                // 0.39999999999999997.
                let kf = k as f64;
                (self.from * (last - kf) + self.to * kf) / last
            })
            .collect()
    }

    /// The grid with the swept PFC in the sweep's mode at `value`, validated.
    fn grid_at(&self, grid: &Grid, value: f64) -> Result<Grid, ValidationError> {
        let setting = match self.quantity {
            SweepQuantity::PPu => PfcSetting::TargetPu(value),
            SweepQuantity::PMw => PfcSetting::TargetMw(value),
            SweepQuantity::NH => PfcSetting::FixedNh(value),
            SweepQuantity::IKa => PfcSetting::CurrentKa(value),
        };
        grid.with_override(&PfcOverride {
            id: self.pfc.clone(),
            setting,
        })
    }
}

/// Why a sweep could not start (a point that fails is a [`SweepPoint`] with `converged = false`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// No PFC has this id.
    #[error("pfc \"{}\": no such PFC in the case", crate::error::esc(.0))]
    UnknownPfc(String),
    /// The id is a DC/DC converter's (a sweep varies a PFC's set-point).
    #[error("\"{}\" is a DC/DC converter, not a PFC: a sweep varies a PFC's target, current or ratio", crate::error::esc(.0))]
    NotAPfc(String),
    /// The PFC is out of service (or at a bus out of service).
    #[error("pfc \"{}\": out of service, nothing to sweep", crate::error::esc(.0))]
    OutOfService(String),
    /// `steps` is 0 or above [`MAX_SWEEP_POINTS`], or a bound is not finite.
    #[error("bad sweep range: {0}")]
    BadRange(String),
    /// The case with the PFC in the sweep's mode is invalid (e.g. no controlled line for a power
    /// sweep).
    #[error("{0}")]
    Invalid(#[from] ValidationError),
}

/// One point of a sweep. Quantities of a point that failed are absent (`None`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPoint {
    /// The swept value (unit of the sweep's quantity).
    pub value: f64,
    /// True when the solve converged.
    pub converged: bool,
    /// Newton iterations of this point (0 when the set-point could not be applied: nothing was
    /// solved).
    pub iterations: usize,
    /// The error of a failed point.
    pub error: Option<String>,
    /// `n_H`.
    pub n_h: Option<f64>,
    /// Series voltage `V_output − V_input`, kV.
    pub dv_kv: Option<f64>,
    /// Converter power `|ΔV·I|`, MW.
    pub converter_mw: Option<f64>,
    /// Whether a power or current target is met (false: held at a limit, see `at_limit`).
    pub target_met: Option<bool>,
    /// The limit the PFC is held at, if any.
    pub at_limit: Option<Limit>,
    /// Power of the controlled line into its `at` end, MW (when the PFC names a line).
    pub p_line_mw: Option<f64>,
    /// Line losses, MW.
    pub losses_mw: Option<f64>,
    /// Power of the slack buses, MW.
    pub slack_mw: Option<f64>,
    /// Number of limit violations (`PowerFlow::violations`).
    pub violations: Option<usize>,
    /// The most loaded line.
    pub worst_line: Option<String>,
    /// Its loading, %.
    pub worst_loading_percent: Option<f64>,
    /// Loading of every line (in [`Sweep::lines`] order), %; absent for a line without a rating.
    pub loading_percent: Vec<Option<f64>>,
}

/// The result of a sweep: one point per value, failed ones included.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sweep {
    /// Case name.
    pub case: String,
    /// The PFC swept.
    pub pfc: String,
    /// The quantity swept.
    pub quantity: SweepQuantity,
    /// Line ids, the order of [`SweepPoint::loading_percent`].
    pub lines: Vec<String>,
    /// The points, in sweep order.
    pub points: Vec<SweepPoint>,
}

/// Points of a sweep solved in sequence by one [`Prepared`] grid, counted from the first point:
/// within a chunk every point is warm-started from the last one that converged and held nothing;
/// the first point of a chunk starts flat. The chunks are solved in parallel (rayon); their
/// boundaries do not depend on the number of threads, so the result is bitwise that of a run on
/// one thread.
pub const SWEEP_CHUNK_LEN: usize = 256;

/// Sweeps one PFC's set-point: the points are cut into chunks of [`SWEEP_CHUNK_LEN`], solved in
/// parallel; within a chunk every point is solved through one [`Prepared`] grid (the PFC in
/// power mode for a power sweep, current mode for a current sweep, fixed mode for an `n_H` sweep)
/// by a [`SetPoint`] applied in place, warm-started from the last point that converged and held
/// nothing, with the limits held by the solve layer. A point that fails is kept with
/// `converged = false` and its error.
///
/// ```
/// use hvdcflow::studies::{sweep, SweepQuantity, SweepSpec};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let spec = SweepSpec { pfc: "SPDC-1".into(), quantity: SweepQuantity::PPu, from: 0.3, to: 0.6, steps: 4 };
/// let s = sweep(&grid, &spec, &hvdcflow::SolveOptions::default()).unwrap();
/// assert_eq!(s.points.len(), 4);
/// assert!(s.points.iter().all(|p| p.converged));
/// // 0.5 pu is the paper's Table III point (the third value).
/// assert!((s.points[2].n_h.unwrap() - (-0.0019749)).abs() < 1e-6);
/// println!("{}", s.to_csv());
/// ```
pub fn sweep(grid: &Grid, spec: &SweepSpec, options: &SolveOptions) -> Result<Sweep, SweepError> {
    sweep_with_progress(grid, spec, options, &|_| {})
}

/// As [`sweep`], calling `progress(n)` as every `n` further points are done (from several
/// threads).
///
/// ```
/// use std::sync::atomic::{AtomicUsize, Ordering};
/// use hvdcflow::studies::{sweep_with_progress, SweepQuantity, SweepSpec};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let spec = SweepSpec { pfc: "SPDC-1".into(), quantity: SweepQuantity::PPu, from: 0.3, to: 0.6, steps: 300 };
/// let done = AtomicUsize::new(0);
/// let s = sweep_with_progress(&grid, &spec, &hvdcflow::SolveOptions::default(), &|n| {
///     done.fetch_add(n, Ordering::Relaxed);
/// })
/// .unwrap();
/// assert_eq!(done.load(Ordering::Relaxed), s.points.len());
/// ```
pub fn sweep_with_progress(
    grid: &Grid,
    spec: &SweepSpec,
    options: &SolveOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Sweep, SweepError> {
    let k = grid.pfc_index(&spec.pfc).ok_or_else(|| {
        if grid.dcdc_index(&spec.pfc).is_some() {
            SweepError::NotAPfc(spec.pfc.clone())
        } else {
            SweepError::UnknownPfc(spec.pfc.clone())
        }
    })?;
    if !grid.pfc_active(k) {
        return Err(SweepError::OutOfService(spec.pfc.clone()));
    }
    if spec.steps == 0 || spec.steps > MAX_SWEEP_POINTS {
        return Err(SweepError::BadRange(format!(
            "steps = {} must lie within 1..={MAX_SWEEP_POINTS}",
            spec.steps
        )));
    }
    if spec.steps.saturating_mul(grid.lines().len().max(1)) > MAX_SWEEP_CELLS {
        return Err(SweepError::BadRange(format!(
            "{} points × {} lines is more than {MAX_SWEEP_CELLS} line loadings to keep",
            spec.steps,
            grid.lines().len()
        )));
    }
    if !(spec.from.is_finite() && spec.to.is_finite()) {
        return Err(SweepError::BadRange("from and to must be finite numbers".into()));
    }
    let values = spec.values();
    // The structure: the PFC in the sweep's mode at the first value. A first n_H that is itself
    // invalid is reported at its point; the structure is built at n_H = 0.
    let n_h_max = grid.pfc(k).n_h_max;
    let bad_ratio = |n: f64| 1.0 + n <= 0.0 || n.abs() > n_h_max;
    let first = match spec.quantity {
        SweepQuantity::NH if bad_ratio(values[0]) => 0.0,
        _ => values[0],
    };
    let base = spec.grid_at(grid, first)?;
    let chunks: Vec<Range<usize>> = (0..values.len())
        .step_by(SWEEP_CHUNK_LEN)
        .map(|s| s..(s + SWEEP_CHUNK_LEN).min(values.len()))
        .collect();
    let points = solve_in_chunks(
        &chunks,
        true,
        progress,
        || Prepared::new(&base, options),
        |prepared, i| solve_point(prepared, grid, spec, k, values[i]),
    );
    Ok(Sweep {
        case: grid.name().to_string(),
        pfc: spec.pfc.clone(),
        quantity: spec.quantity,
        lines: grid.lines().iter().map(|l| l.id.clone()).collect(),
        points,
    })
}

/// The point at `value` of PFC `k`, solved by `prepared` (warm-started from its last solution).
fn solve_point(
    prepared: &mut Prepared<'_>,
    grid: &Grid,
    spec: &SweepSpec,
    k: PfcIx,
    value: f64,
) -> SweepPoint {
    let failed = |error: String, iterations: usize| SweepPoint {
        value,
        converged: false,
        iterations,
        error: Some(error),
        n_h: None,
        dv_kv: None,
        converter_mw: None,
        target_met: None,
        at_limit: None,
        p_line_mw: None,
        losses_mw: None,
        slack_mw: None,
        violations: None,
        worst_line: None,
        worst_loading_percent: None,
        loading_percent: vec![None; grid.lines().len()],
    };
    let n_h_max = grid.pfc(k).n_h_max;
    let set = match spec.quantity {
        SweepQuantity::PPu => SetPoint::PfcTarget {
            pfc: k,
            p: Power::Pu(value),
        },
        SweepQuantity::PMw => SetPoint::PfcTarget {
            pfc: k,
            p: Power::Mw(value),
        },
        SweepQuantity::NH if 1.0 + value <= 0.0 => {
            let e = format!(
                "pfc \"{}\": n_h = {value} gives 1 + n_h <= 0",
                crate::error::esc(&spec.pfc)
            );
            return failed(e, 0);
        }
        SweepQuantity::NH if value.abs() > n_h_max => {
            let e = ValidationError::BadValue {
                kind: ElementKind::Pfc,
                id: spec.pfc.clone(),
                field: "n_h",
                value,
                requirement: "must not exceed n_h_max in magnitude",
            };
            return failed(e.to_string(), 0);
        }
        SweepQuantity::NH => SetPoint::PfcRatio { pfc: k, n_h: value },
        SweepQuantity::IKa => SetPoint::PfcCurrent { pfc: k, i_ka: value },
    };
    if let Err(e) = prepared.apply(&set) {
        return failed(e.to_string(), 0);
    }
    match prepared.solve() {
        Ok(solution) => {
            let iterations = solution.outcome().iterations;
            let pf = solution.report();
            match pf.first_non_finite() {
                Some((element, quantity)) => {
                    let e = crate::SolveError::NonFiniteResult { element, quantity };
                    prepared.reset_start();
                    failed(e.to_string(), iterations)
                }
                None => point(&pf, grid.pfc(k), value, iterations),
            }
        }
        Err(f) => failed(f.message.clone(), f.iterations),
    }
}

fn point(pf: &PowerFlow, pfc: &crate::Pfc, value: f64, iterations: usize) -> SweepPoint {
    let r = pf.pfc(&pfc.id);
    // The controlled line's power into its `at` end, in every mode (the case's line in fixed mode).
    let p_line_mw = pfc.control.as_ref().and_then(|c| {
        let l = pf.line(&c.line)?;
        Some(if l.to == c.at { -l.p_to_mw } else { -l.p_from_mw })
    });
    let worst = worst_loading(pf);
    SweepPoint {
        value,
        converged: true,
        iterations,
        error: None,
        n_h: r.map(|r| r.n_h),
        dv_kv: r.map(|r| r.dv_kv),
        converter_mw: r.map(|r| r.converter_mw),
        target_met: r.and_then(|r| r.target_met),
        at_limit: r.and_then(|r| r.at_limit),
        p_line_mw,
        losses_mw: Some(pf.losses_mw),
        slack_mw: Some(slack_mw(pf)),
        violations: Some(violation_count(pf)),
        worst_line: worst.as_ref().map(|w| w.0.clone()),
        worst_loading_percent: worst.map(|w| w.1),
        loading_percent: pf.lines.iter().map(|l| l.loading_percent).collect(),
    }
}

impl Sweep {
    /// The column name of the swept value: `p_target_pu`, `p_target_mw` or `n_h_set`.
    pub fn value_column(&self) -> &'static str {
        match self.quantity {
            SweepQuantity::PPu => "p_target_pu",
            SweepQuantity::PMw => "p_target_mw",
            SweepQuantity::NH => "n_h_set",
            SweepQuantity::IKa => "i_target_ka",
        }
    }

    /// One plain CSV table, one row per point: the swept value, `converged`, `iterations`, `n_h`,
    /// `dv_kv`, `converter_mw`, `target_met`, `at_limit`, `p_line_mw`, `losses_mw`, `slack_mw`, `violations`, `worst_line`,
    /// `worst_loading_percent`, one `<line id>.loading_percent` column per line (the time series'
    /// `<element id>.<quantity>`), and `error` (empty fields for absent values; the error of a
    /// failed point, CSV-quoted).
    pub fn to_csv(&self) -> String {
        let mut header = vec![
            self.value_column().to_string(),
            "converged".into(),
            "iterations".into(),
            "n_h".into(),
            "dv_kv".into(),
            "converter_mw".into(),
            "target_met".into(),
            "at_limit".into(),
            "p_line_mw".into(),
            "losses_mw".into(),
            "slack_mw".into(),
            "violations".into(),
            "worst_line".into(),
            "worst_loading_percent".into(),
        ];
        header.extend(self.lines.iter().map(|l| format!("{l}.loading_percent")));
        header.push("error".into());
        let mut out: String = header.iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(",");
        out.push('\n');
        // Every cell straight into the buffer (no string per cell).
        out.reserve(self.points.len() * header.len() * 12);
        let num = |out: &mut String, x: Option<f64>| {
            out.push(',');
            Value::finite(x).write_csv(out);
        };
        for p in &self.points {
            use std::fmt::Write;
            Value::finite(Some(p.value)).write_csv(&mut out);
            let _ = write!(out, ",{},{}", p.converged, p.iterations);
            num(&mut out, p.n_h);
            num(&mut out, p.dv_kv);
            num(&mut out, p.converter_mw);
            out.push(',');
            if let Some(t) = p.target_met {
                let _ = write!(out, "{t}");
            }
            out.push(',');
            out.push_str(p.at_limit.map(|l| l.keyword()).unwrap_or(""));
            num(&mut out, p.p_line_mw);
            num(&mut out, p.losses_mw);
            num(&mut out, p.slack_mw);
            out.push(',');
            if let Some(v) = p.violations {
                let _ = write!(out, "{v}");
            }
            out.push(',');
            out.push_str(&csv_field(p.worst_line.as_deref().unwrap_or("")));
            num(&mut out, p.worst_loading_percent);
            for &x in &p.loading_percent {
                num(&mut out, x);
            }
            out.push(',');
            out.push_str(&csv_field(p.error.as_deref().unwrap_or("")));
            out.push('\n');
        }
        out
    }

    /// An aligned text table: one row per point, the PFC's quantities, totals and every line's
    /// loading.
    pub fn to_table(&self) -> String {
        let unit = match self.quantity {
            SweepQuantity::PPu => "target (pu)",
            SweepQuantity::PMw => "target (MW)",
            SweepQuantity::NH => "n_H set",
            SweepQuantity::IKa => "target (kA)",
        };
        let mut header: Vec<String> = [
            unit,
            "conv",
            "n_H",
            "dV (kV)",
            "converter (MW)",
            "at limit",
            "P line (MW)",
            "losses (MW)",
            "slack (MW)",
            "viol",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        header.extend(self.lines.iter().map(|l| format!("{} (%)", crate::error::esc(l))));
        let rows: Vec<Vec<String>> = self
            .points
            .iter()
            .map(|p| {
                let mut r = vec![
                    format!("{}", (p.value * 1e12).round() / 1e12),
                    if p.converged { "yes".into() } else { "NO".into() },
                    cell(p.n_h, 7),
                    cell(p.dv_kv, 4),
                    cell(p.converter_mw, 4),
                    p.at_limit.map_or_else(|| "-".into(), |l| l.keyword().to_string()),
                    cell(p.p_line_mw, 3),
                    cell(p.losses_mw, 4),
                    cell(p.slack_mw, 3),
                    p.violations.map_or("-".into(), |v| v.to_string()),
                ];
                r.extend(p.loading_percent.iter().map(|&x| cell(x, 1)));
                r
            })
            .collect();
        let converged = self.points.iter().filter(|p| p.converged).count();
        let mut out = format!(
            "{}: sweep of pfc {} ({}), {} points, {} converged\n\n",
            crate::error::esc(&self.case),
            crate::error::esc(&self.pfc),
            self.quantity.keyword(),
            self.points.len(),
            converged
        );
        out.push_str(&text_table(&header, &rows));
        for p in self.points.iter().filter(|p| !p.converged) {
            out.push_str(&format!(
                "point {}: {}\n",
                p.value,
                crate::error::esc(p.error.as_deref().unwrap_or("failed"))
            ));
        }
        out
    }

    /// One JSON document (the [`Sweep`] fields; absent values are `null`).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}
