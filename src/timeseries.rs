//! Time series: one power flow per row of a profile that overrides set-points (and outages) of a
//! case, solved with warm starts, in parallel across cores.
//!
//! # The profile
//!
//! A CSV file with a header row. The first column is `step`, a label copied to the output
//! unchanged. Every other column is named `<element id>.<field>` and overrides that case-file field
//! of that element for the row:
//!
//! | element | fields |
//! |---|---|
//! | P bus | `p_mw` or `p_pu` |
//! | droop bus | `p_set_mw` or `p_set_pu`, `v_set_pu` |
//! | slack bus | `v_pu` |
//! | PFC in power mode | `p_target_mw` or `p_target_pu` |
//! | PFC in current mode | `i_target_ka` (per circuit, into the controlled line's `at` end) |
//! | PFC in fixed mode | `n_h` |
//! | any bus, line, PFC or DC/DC converter | `in_service` (`0` or `1`) |
//!
//! An empty cell keeps the case value. Every error — an unknown element or field, a field the
//! element's type does not have, a column given twice (also in both unit forms), a value that does
//! not parse or is outside the case file's bounds, a row with the wrong number of cells — is found
//! by [`Profile::parse`] before anything is solved and names the line, the column and the value.
//!
//! # The run
//!
//! [`run`] splits the rows into contiguous chunks of [`TimeSeriesOptions::chunk_len`] rows,
//! counted from the profile's first row, and solves the chunks in parallel (rayon). Within a chunk
//! every step starts from the previous step's solution (a warm start); a warm-started solve that
//! fails is retried once from the flat start. Each chunk keeps one [`Problem`] and
//! [`Workspace`] per set of outages and changes the set-points in place
//! ([`Problem::set_bus`],
//! [`Problem::set_pfc_target`], [`Problem::set_pfc_ratio`]), so the factorization's symbolic
//! analysis is reused. Because the chunk boundaries do not depend on the number of threads, the
//! parallel result is bitwise the sequential one.
//!
//! A step whose PFC (or DC/DC) target lies beyond the device's limits is solved again by
//! [`crate::solve`], which holds the device at the binding limit and reports `target_met = false`
//! (with [`SolveOptions::strict_limits`] the step fails instead). `violations` counts the limit
//! violations as the full report lists them.
//!
//! ```
//! use hvdcflow::timeseries::{run, Profile, TimeSeriesOptions};
//!
//! let grid = hvdcflow::parse_case(include_str!("../data/cigre_dcs3.toml"), "cigre_dcs3.toml")?;
//! let csv = "step,Bb-C2.p_mw,Bb-B1.p_pu,SPDC-1.p_target_pu\n\
//!            0,450,-0.5,0.5\n\
//!            1,300,,0.4\n";
//! let profile = Profile::parse(csv, "profile.csv", &grid)?;
//! let steps = run(&grid, &profile, &TimeSeriesOptions::default())?;
//! assert!(steps.iter().all(|s| s.converged));
//! // Step 0 is the case itself: Table III of the paper, n_H = -0.0019749.
//! let s0 = steps[0].state.as_ref().unwrap();
//! assert!((s0.pfc_n_h[0] - (-0.0019749)).abs() < 1e-6);
//! // The CSV of the contract: header, then one row per step.
//! let text = hvdcflow::timeseries::to_csv(&grid, &profile, &steps, true);
//! assert!(text.starts_with("step,converged,iterations,max_mismatch_pu,losses_mw,Bb-A1.v_pu,"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::BTreeMap;
use std::io::Read;
use std::ops::Range;
use std::path::Path;

use rayon::prelude::*;

use crate::error::esc;
use crate::model::{BusKind, Grid, PfcMode};
use crate::network::{BusIx, Network, PfcIx, PuBus, PuPfcControl};
use crate::solver::{Outcome, Problem, SolveOptions, Termination, Workspace};
use crate::units::{MAX_P_PU, MAX_V_PU, MIN_V_PU};

/// Largest profile file read, bytes (as for case files).
pub const MAX_PROFILE_BYTES: u64 = 256 * 1024 * 1024;

/// Default [`TimeSeriesOptions::chunk_len`].
pub const DEFAULT_CHUNK_LEN: usize = 256;

/// An error in a profile, found before anything is solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct ProfileError {
    /// The profile's name in messages (its path, or `<stdin>`).
    pub file: String,
    /// Line in the file (1 = the header), when the error is in one.
    pub line: Option<usize>,
    /// The column's header, when the error is in one.
    pub column: Option<String>,
    /// The offending value as written, when there is one.
    pub value: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl ProfileError {
    fn render(&self) -> String {
        let mut s = esc(&self.file);
        if let Some(l) = self.line {
            s.push_str(&format!(", line {l}"));
        }
        if let Some(c) = &self.column {
            s.push_str(&format!(", column \"{}\"", shorten(c)));
        }
        if let Some(v) = &self.value {
            s.push_str(&format!(", value \"{}\"", shorten(v)));
        }
        s.push_str(": ");
        s.push_str(&self.message);
        s
    }
}

/// Escapes and cuts a quoted piece of input to 80 characters.
fn shorten(s: &str) -> String {
    let e = esc(s);
    if e.chars().count() > 80 {
        let cut: String = e.chars().take(77).collect();
        format!("{cut}...")
    } else {
        e
    }
}

/// A run that cannot start: the profile was parsed against another grid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TimeSeriesError {
    /// The profile's element indices do not fit the grid.
    #[error("the profile was parsed against another grid (element counts differ)")]
    GridMismatch,
}

/// An element of the case, by kind and index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ElementRef {
    /// A bus.
    Bus(usize),
    /// A line.
    Line(usize),
    /// A PFC.
    Pfc(usize),
    /// A DC/DC converter.
    Dcdc(usize),
}

/// What a profile column overrides. Powers are stored in per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// A P bus's injection, pu.
    BusP(usize),
    /// A slack bus's voltage, pu.
    SlackV(usize),
    /// A droop bus's `P_set`, pu.
    DroopP(usize),
    /// A droop bus's `V_set`, pu.
    DroopV(usize),
    /// A power-mode PFC's target, pu.
    PfcTarget(usize),
    /// A current-mode PFC's target, pu of the controlled line's current base (all circuits).
    PfcCurrent(usize),
    /// A fixed-mode PFC's ratio.
    PfcRatio(usize),
    /// An element in service (1) or out (0).
    InService(ElementRef),
}

/// A parsed profile, resolved against one grid: per row, one value per column (empty cells hold
/// the case value).
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    name: String,
    shape: [usize; 4],
    headers: Vec<String>,
    targets: Vec<Target>,
    labels: Vec<String>,
    lines: Vec<usize>,
    values: Vec<f64>,
}

/// Splits CSV text into records (RFC 4180: quoted fields, doubled quotes, CRLF), each with the
/// line it starts on. Blank lines are skipped.
/// A CSV record: the line it starts on and its fields.
type Record = (usize, Vec<String>);

fn records(text: &str) -> Result<Vec<Record>, (usize, String)> {
    let mut out = Vec::new();
    let mut chars = text.chars().peekable();
    let mut line = 1usize;
    let text_start = text.strip_prefix('\u{feff}').is_some();
    if text_start {
        chars.next();
    }
    while chars.peek().is_some() {
        let start = line;
        let mut fields = Vec::new();
        let mut field = String::new();
        let mut quoted_field = false;
        loop {
            match chars.next() {
                None => {
                    fields.push(std::mem::take(&mut field));
                    break;
                }
                Some('"') if field.is_empty() && !quoted_field => {
                    quoted_field = true;
                    loop {
                        match chars.next() {
                            None => return Err((start, "a quoted field is not closed".into())),
                            Some('"') if chars.peek() == Some(&'"') => {
                                chars.next();
                                field.push('"');
                            }
                            Some('"') => break,
                            Some(c) => {
                                if c == '\n' {
                                    line += 1;
                                }
                                field.push(c);
                            }
                        }
                    }
                    match chars.peek() {
                        None | Some(',') | Some('\n') | Some('\r') => {}
                        Some(_) => return Err((line, "text after a closing quote".into())),
                    }
                }
                Some(',') => {
                    fields.push(std::mem::take(&mut field));
                    quoted_field = false;
                }
                Some('\r') if chars.peek() == Some(&'\n') => {}
                Some('\n') => {
                    fields.push(std::mem::take(&mut field));
                    line += 1;
                    break;
                }
                Some(c) => field.push(c),
            }
        }
        let blank = fields.len() == 1 && fields[0].trim().is_empty() && !quoted_field;
        if !blank {
            out.push((start, fields));
        }
    }
    Ok(out)
}

impl Profile {
    /// Reads and parses the profile at `path` (at most [`MAX_PROFILE_BYTES`], UTF-8).
    pub fn load(path: impl AsRef<Path>, grid: &Grid) -> Result<Profile, ProfileError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let fail = |message: String| ProfileError {
            file: name.clone(),
            line: None,
            column: None,
            value: None,
            message,
        };
        let file = std::fs::File::open(path).map_err(|e| fail(format!("cannot read it: {e}")))?;
        Self::read(file, &name, grid)
    }

    /// Reads and parses a profile from `reader` (at most [`MAX_PROFILE_BYTES`], UTF-8), naming it
    /// `name` in messages.
    pub fn read(reader: impl Read, name: &str, grid: &Grid) -> Result<Profile, ProfileError> {
        let fail = |line: Option<usize>, message: String| ProfileError {
            file: name.to_string(),
            line,
            column: None,
            value: None,
            message,
        };
        let mut bytes = Vec::new();
        reader
            .take(MAX_PROFILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| fail(None, format!("cannot read it: {e}")))?;
        if bytes.len() as u64 > MAX_PROFILE_BYTES {
            return Err(fail(
                None,
                format!("larger than the {MAX_PROFILE_BYTES}-byte limit"),
            ));
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            let offset = e.utf8_error().valid_up_to();
            let line = e.as_bytes()[..offset].iter().filter(|&&b| b == b'\n').count() + 1;
            fail(
                Some(line),
                format!("not UTF-8 (first invalid byte at offset {offset})"),
            )
        })?;
        Self::parse(&text, name, grid)
    }

    /// Parses profile text against `grid`, naming it `name` in messages. Every element id, field
    /// and value is checked here.
    pub fn parse(text: &str, name: &str, grid: &Grid) -> Result<Profile, ProfileError> {
        let err =
            |line: Option<usize>, column: Option<&str>, value: Option<&str>, message: String| ProfileError {
                file: name.to_string(),
                line,
                column: column.map(str::to_string),
                value: value.map(str::to_string),
                message,
            };
        let recs = records(text).map_err(|(line, m)| err(Some(line), None, None, m))?;
        let mut recs = recs.into_iter();
        let Some((hline, header)) = recs.next() else {
            return Err(err(None, None, None, "empty: a header row is needed".into()));
        };
        if header.first().map(|h| h.trim()) != Some("step") {
            return Err(err(
                Some(hline),
                header.first().map(String::as_str),
                None,
                "the first column must be `step`".into(),
            ));
        }
        let mut targets = Vec::new();
        let mut defaults = Vec::new();
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        for h in &header[1..] {
            let h = h.trim();
            let bad = |m: String| err(Some(hline), Some(h), None, m);
            let Some((id, field)) = h.rsplit_once('.') else {
                return Err(bad("a column must be named `<element id>.<field>`".into()));
            };
            let (target, default, scale) = resolve(grid, id, field).map_err(bad)?;
            // One column per quantity: `p_mw` and `p_pu` of one bus are the same quantity.
            let key = format!("{target:?}");
            if let Some(prev) = seen.insert(key, h.to_string()) {
                return Err(bad(format!(
                    "overrides the same quantity as column \"{}\"",
                    esc(&prev)
                )));
            }
            targets.push((target, scale));
            defaults.push(default);
        }
        let mut labels = Vec::new();
        let mut lines = Vec::new();
        let mut values = Vec::new();
        for (line, rec) in recs {
            if rec.len() != header.len() {
                return Err(err(
                    Some(line),
                    None,
                    None,
                    format!("{} cells, the header has {}", rec.len(), header.len()),
                ));
            }
            labels.push(rec[0].clone());
            lines.push(line);
            for (k, cell) in rec[1..].iter().enumerate() {
                let (target, scale) = targets[k];
                let h = header[k + 1].trim();
                let c = cell.trim();
                if c.is_empty() {
                    values.push(defaults[k]);
                    continue;
                }
                let bad = |m: &str| err(Some(line), Some(h), Some(cell), m.to_string());
                let x: f64 = c.parse().map_err(|_| bad("not a number"))?;
                if !x.is_finite() {
                    return Err(bad("not a finite number"));
                }
                let v = x * scale;
                match target {
                    Target::BusP(_) | Target::DroopP(_) | Target::PfcTarget(_) | Target::PfcCurrent(_) => {
                        if v.abs() > MAX_P_PU || !v.is_finite() {
                            return Err(bad("beyond 1e6 pu in magnitude"));
                        }
                    }
                    Target::SlackV(_) | Target::DroopV(_) => {
                        if !(MIN_V_PU..=MAX_V_PU).contains(&v) {
                            return Err(bad("a voltage set-point must be within 0.01..=10 pu"));
                        }
                    }
                    Target::PfcRatio(e) => {
                        let max = grid.pfcs()[e].n_h_max;
                        if v <= -1.0 || v.abs() > max {
                            return Err(err(
                                Some(line),
                                Some(h),
                                Some(cell),
                                format!(
                                    "a fixed ratio must satisfy |n_h| <= n_h_max = {max} and 1 + n_h > 0"
                                ),
                            ));
                        }
                    }
                    Target::InService(_) => {
                        if v != 0.0 && v != 1.0 {
                            return Err(bad("in_service must be 0 or 1"));
                        }
                    }
                }
                values.push(v);
            }
        }
        Ok(Profile {
            name: name.to_string(),
            shape: shape(grid),
            headers: header[1..].iter().map(|h| h.trim().to_string()).collect(),
            targets: targets.into_iter().map(|t| t.0).collect(),
            labels,
            lines,
            values,
        })
    }

    /// Number of data rows (steps).
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True when the profile has no data rows.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The profile's name in messages.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The label (`step` cell) of each row.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The line in the file of each row.
    pub fn lines(&self) -> &[usize] {
        &self.lines
    }

    /// The override columns' headers (without `step`).
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// What each override column sets.
    pub fn targets(&self) -> &[Target] {
        &self.targets
    }

    /// The values of row `row` (per unit for powers; 0/1 for `in_service`), one per column.
    pub fn row(&self, row: usize) -> Option<&[f64]> {
        let n = self.targets.len();
        self.values.get(row * n..(row + 1) * n)
    }
}

/// Element counts of a grid, to tell whether a profile was parsed against it.
fn shape(grid: &Grid) -> [usize; 4] {
    [
        grid.buses().len(),
        grid.lines().len(),
        grid.pfcs().len(),
        grid.dcdcs().len(),
    ]
}

/// Factor from a column's unit to the stored one: MW → pu for `_mw` powers.
fn unit_scale(field: &str, base_power_mw: f64) -> f64 {
    if field.ends_with("_mw") {
        1.0 / base_power_mw
    } else {
        1.0
    }
}

/// Resolves `<id>.<field>` against the grid: what it sets, the case value (stored unit) and the
/// factor from the column's unit to the stored one.
fn resolve(grid: &Grid, id: &str, field: &str) -> Result<(Target, f64, f64), String> {
    let b = grid.bases();
    let scale = unit_scale(field, b.power_mw);
    resolve_target(grid, id, field).map(|(t, v)| match t {
        // kA per circuit → pu of the line's current base, all circuits (as `network.rs`).
        Target::PfcCurrent(e) => {
            let k = current_scale(grid, e);
            (t, v * k, k)
        }
        _ => (t, v, scale),
    })
}

/// kA per circuit of PFC `e`'s controlled line → pu of its current base, all circuits.
fn current_scale(grid: &Grid, e: usize) -> f64 {
    let line = grid.pfcs()[e]
        .control
        .as_ref()
        .and_then(|c| grid.line_index(&c.line));
    match line {
        Some(l) => {
            let line = &grid.lines()[l];
            let from = grid.bus_index(&line.from).unwrap_or(0);
            f64::from(line.circuits) * grid.bus_base_kv(from) / grid.bases().power_mw
        }
        None => f64::NAN,
    }
}

fn resolve_target(grid: &Grid, id: &str, field: &str) -> Result<(Target, f64), String> {
    let b = grid.bases();
    let bus = grid.bus_index(id);
    let pfc = grid.pfc_index(id);
    if field == "in_service" {
        let mut found = Vec::new();
        if let Some(k) = bus {
            found.push((ElementRef::Bus(k), grid.buses()[k].in_service));
        }
        if let Some(k) = grid.line_index(id) {
            found.push((ElementRef::Line(k), grid.lines()[k].in_service));
        }
        if let Some(k) = pfc {
            found.push((ElementRef::Pfc(k), grid.pfcs()[k].in_service));
        }
        if let Some(k) = grid.dcdc_index(id) {
            found.push((ElementRef::Dcdc(k), grid.dcdcs()[k].in_service));
        }
        return match found.as_slice() {
            [] => Err(format!("no bus, line, pfc or dcdc has the id \"{}\"", esc(id))),
            [(e, on)] => Ok((Target::InService(*e), if *on { 1.0 } else { 0.0 })),
            _ => Err(format!(
                "the id \"{}\" names elements of several kinds; in_service is ambiguous",
                esc(id)
            )),
        };
    }
    if let Some(k) = bus {
        let kind = &grid.buses()[k].kind;
        let wrong = |need: &str| {
            Err(format!(
                "`{}` applies to {need} buses; bus \"{}\" is a {} bus",
                esc(field),
                esc(id),
                kind.keyword()
            ))
        };
        return match (field, kind) {
            ("p_mw" | "p_pu", BusKind::P { p_mw }) => Ok((Target::BusP(k), b.p_to_pu(*p_mw))),
            ("p_mw" | "p_pu", _) => wrong("P"),
            ("v_pu", BusKind::Slack { v_pu }) => Ok((Target::SlackV(k), *v_pu)),
            ("v_pu", _) => wrong("slack"),
            ("p_set_mw" | "p_set_pu", BusKind::Droop { p_set_mw, .. }) => {
                Ok((Target::DroopP(k), b.p_to_pu(*p_set_mw)))
            }
            ("v_set_pu", BusKind::Droop { v_set_pu, .. }) => Ok((Target::DroopV(k), *v_set_pu)),
            ("p_set_mw" | "p_set_pu" | "v_set_pu", _) => wrong("droop"),
            _ => Err(format!(
                "unknown bus field `{}` (p_mw, p_pu, p_set_mw, p_set_pu, v_set_pu, v_pu, in_service)",
                esc(field)
            )),
        };
    }
    if let Some(k) = pfc {
        let p = &grid.pfcs()[k];
        return match (field, p.mode) {
            ("p_target_mw" | "p_target_pu", PfcMode::Power { p_target_mw }) => {
                Ok((Target::PfcTarget(k), b.p_to_pu(p_target_mw)))
            }
            ("p_target_mw" | "p_target_pu", m) => Err(format!(
                "`{}` applies to a pfc in power mode; pfc \"{}\" is {}",
                esc(field),
                esc(id),
                m.keyword()
            )),
            ("n_h", PfcMode::Fixed) => Ok((Target::PfcRatio(k), p.n_h)),
            ("n_h", m) => Err(format!(
                "`n_h` applies to a pfc in fixed mode; pfc \"{}\" is {}",
                esc(id),
                m.keyword()
            )),
            ("i_target_ka", PfcMode::Current { i_target_ka }) => Ok((Target::PfcCurrent(k), i_target_ka)),
            ("i_target_ka", m) => Err(format!(
                "`i_target_ka` applies to a pfc in current mode; pfc \"{}\" is {}",
                esc(id),
                m.keyword()
            )),
            _ => Err(format!(
                "unknown pfc field `{}` (p_target_mw, p_target_pu, i_target_ka, n_h, in_service)",
                esc(field)
            )),
        };
    }
    if grid.line_index(id).is_some() || grid.dcdc_index(id).is_some() {
        return Err(format!(
            "unknown field `{}` for \"{}\" (only in_service can be given for lines and dcdcs)",
            esc(field),
            esc(id)
        ));
    }
    Err(format!("no element of the case has the id \"{}\"", esc(id)))
}

/// How a time series is run.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeSeriesOptions {
    /// The Newton options of every step.
    pub solve: SolveOptions,
    /// The rows to solve (0-based data rows, end exclusive; clamped to the profile), or all.
    pub steps: Option<Range<usize>>,
    /// Solve the chunks in parallel (rayon); the result is the same either way.
    pub parallel: bool,
    /// Start each step from the previous step's solution within a chunk (else from flat start).
    pub warm_start: bool,
    /// Rows per chunk, counted from the profile's first row (at least 1).
    pub chunk_len: usize,
}

impl Default for TimeSeriesOptions {
    fn default() -> Self {
        TimeSeriesOptions {
            solve: SolveOptions::default(),
            steps: None,
            parallel: true,
            warm_start: true,
            chunk_len: DEFAULT_CHUNK_LEN,
        }
    }
}

/// The state of a converged step in engineering units, in case order of the elements.
#[derive(Debug, Clone, PartialEq)]
pub struct StepState {
    /// Line losses (series and shunt), MW.
    pub losses_mw: f64,
    /// Bus voltages, pu.
    pub bus_v_pu: Vec<f64>,
    /// Bus net injections into the grid, MW.
    pub bus_p_mw: Vec<f64>,
    /// Power from each line's `from` bus into it, MW.
    pub line_p_from_mw: Vec<f64>,
    /// Power from each line's `to` bus into it, MW.
    pub line_p_to_mw: Vec<f64>,
    /// `|I| / rated current · 100`, when the line has a rating.
    pub line_loading_percent: Vec<Option<f64>>,
    /// PFC ratios.
    pub pfc_n_h: Vec<f64>,
    /// Power through each PFC, output → input, MW.
    pub pfc_p_mw: Vec<f64>,
    /// Power each PFC's own converter handles, `|ΔV·I|`, MW.
    pub pfc_converter_mw: Vec<f64>,
    /// Whether a power-mode PFC met its target (`None` for blocked, fixed or out of service).
    pub pfc_target_met: Vec<Option<bool>>,
    /// Limit violations, counted as the full report lists them: bus voltages outside their
    /// limits, line currents and powers beyond their ratings, PFC converter and DC/DC powers beyond
    /// theirs.
    pub violations: usize,
}

/// The result of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// The profile row (0-based data row).
    pub row: usize,
    /// True when the step's power flow converged.
    pub converged: bool,
    /// Newton iterations of the step (of the retry, if the warm start failed).
    pub iterations: usize,
    /// Largest mismatch at the last iterate, pu (NaN when nothing was solved).
    pub max_mismatch_pu: f64,
    /// The state, for a converged step.
    pub state: Option<StepState>,
    /// Why the step failed.
    pub error: Option<String>,
}

/// The grid and problem of one set of outages.
struct Built {
    grid: Grid,
    problem: Problem,
    /// Bus in service, per bus (set-points of the others are skipped).
    bus_on: Vec<bool>,
}

/// Builds the grid with the outages of `key` (the `in_service` columns' values, in column order).
fn build(grid: &Grid, in_service: &[(ElementRef, bool)]) -> Result<Built, String> {
    let grid = if in_service.is_empty() {
        grid.clone()
    } else {
        let (name, bases, mut buses, mut lines, mut pfcs, mut dcdcs) = grid.clone().into_all_parts();
        for &(e, on) in in_service {
            match e {
                ElementRef::Bus(k) => buses[k].in_service = on,
                ElementRef::Line(k) => lines[k].in_service = on,
                ElementRef::Pfc(k) => pfcs[k].in_service = on,
                ElementRef::Dcdc(k) => dcdcs[k].in_service = on,
            }
        }
        Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs)
            .map_err(|e| format!("with these outages the case is invalid: {e}"))?
    };
    let problem = Problem::from_network(Network::from_grid(&grid));
    let bus_on = grid.buses().iter().map(|b| b.in_service).collect();
    Ok(Built {
        grid,
        problem,
        bus_on,
    })
}

/// Describes why a solve stopped.
fn describe(grid: &Grid, out: &Outcome) -> String {
    match &out.termination {
        Termination::Converged => "converged".into(),
        Termination::MaxIterations => format!(
            "did not converge in {} iterations (largest mismatch {:e} pu)",
            out.iterations,
            out.max_mismatch_pu()
        ),
        Termination::TargetOutOfReach { pfc } => match grid.pfcs().get(pfc.0) {
            Some(p) => format!("the power target of pfc \"{}\" is out of reach", esc(&p.id)),
            None => "a dcdc power set-point is out of reach".into(),
        },
        Termination::SingularJacobian { .. } => "the Jacobian is singular".into(),
        Termination::Diverged { .. } => format!("diverged after {} iterations", out.iterations),
        other => format!("failed: {other:?}"),
    }
}

/// Per-chunk solver state of one set of outages.
struct Slot {
    problem: Problem,
    ws: Workspace,
    last: Option<Vec<f64>>,
    scratch: Scratch,
}

/// Buffers of [`step_state`], reused across the steps of a chunk.
#[derive(Default)]
struct Scratch {
    cur: Vec<f64>,
    size: Vec<f64>,
    p_calc: Vec<f64>,
    p_ext: Vec<f64>,
    through: Vec<f64>,
}

/// How bus set-points are rebuilt each step from the profile's columns.
struct BusPlan {
    bus: usize,
    base: PuBus,
    p_col: Option<usize>,
    v_col: Option<usize>,
}

/// Everything a chunk needs, shared read-only.
struct Plan<'a> {
    profile: &'a Profile,
    built: Vec<Result<Built, String>>,
    key_of_row: Vec<usize>,
    buses: Vec<BusPlan>,
    pfc_cols: Vec<(usize, usize)>,
    options: &'a TimeSeriesOptions,
}

/// Solves the steps of `profile` (see the module documentation); results in row order.
pub fn run(
    grid: &Grid,
    profile: &Profile,
    options: &TimeSeriesOptions,
) -> Result<Vec<StepResult>, TimeSeriesError> {
    run_with_progress(grid, profile, options, &|_| {})
}

/// As [`run`], calling `progress(n)` as every `n` further steps are done (from several threads).
pub fn run_with_progress(
    grid: &Grid,
    profile: &Profile,
    options: &TimeSeriesOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<StepResult>, TimeSeriesError> {
    if profile.shape != shape(grid) {
        return Err(TimeSeriesError::GridMismatch);
    }
    let range = step_range(profile, options.steps.clone());
    let b = grid.bases();
    // Bus set-point plans.
    let mut buses: BTreeMap<usize, BusPlan> = BTreeMap::new();
    let mut pfc_cols = Vec::new();
    let mut service_cols = Vec::new();
    for (c, t) in profile.targets.iter().enumerate() {
        let bus = match *t {
            Target::BusP(k) | Target::SlackV(k) | Target::DroopP(k) | Target::DroopV(k) => k,
            Target::PfcTarget(e) | Target::PfcCurrent(e) | Target::PfcRatio(e) => {
                pfc_cols.push((e, c));
                continue;
            }
            Target::InService(e) => {
                service_cols.push((e, c));
                continue;
            }
        };
        let plan = buses.entry(bus).or_insert_with(|| BusPlan {
            bus,
            base: PuBus::from_kind(&grid.buses()[bus].kind, &b),
            p_col: None,
            v_col: None,
        });
        match t {
            Target::BusP(_) | Target::DroopP(_) => plan.p_col = Some(c),
            _ => plan.v_col = Some(c),
        }
    }
    // One problem per set of outages among the rows run.
    let mut keys: BTreeMap<Vec<bool>, usize> = BTreeMap::new();
    let mut key_of_row = vec![0usize; profile.len()];
    let mut built = Vec::new();
    for r in range.clone() {
        let row = profile.row(r).unwrap_or(&[]);
        let key: Vec<bool> = service_cols
            .iter()
            .map(|&(_, c)| row.get(c) == Some(&1.0))
            .collect();
        let next = keys.len();
        let k = *keys.entry(key.clone()).or_insert(next);
        if k == next {
            let set: Vec<(ElementRef, bool)> = service_cols
                .iter()
                .zip(&key)
                .map(|(&(e, _), &on)| (e, on))
                .collect();
            built.push(build(grid, &set));
        }
        key_of_row[r] = k;
    }
    let plan = Plan {
        profile,
        built,
        key_of_row,
        buses: buses.into_values().collect(),
        pfc_cols,
        options,
    };
    let chunk = options.chunk_len.max(1);
    // Chunks: [range.start, next multiple of chunk), then whole chunks, then the rest.
    let mut chunks = Vec::new();
    let mut s = range.start;
    while s < range.end {
        let e = ((s / chunk + 1) * chunk).min(range.end);
        chunks.push(s..e);
        s = e;
    }
    let solve_chunk = |rows: &Range<usize>| -> Vec<StepResult> {
        let mut slots: Vec<Option<Slot>> = (0..plan.built.len()).map(|_| None).collect();
        let mut out = Vec::with_capacity(rows.len());
        let mut pending = 0;
        for r in rows.clone() {
            out.push(solve_step(&plan, &mut slots, r));
            pending += 1;
            if pending == 64 {
                progress(pending);
                pending = 0;
            }
        }
        if pending > 0 {
            progress(pending);
        }
        out
    };
    let results: Vec<Vec<StepResult>> = if options.parallel {
        chunks.par_iter().map(solve_chunk).collect()
    } else {
        chunks.iter().map(solve_chunk).collect()
    };
    Ok(results.into_iter().flatten().collect())
}

/// The rows `steps` selects, clamped to the profile.
pub fn step_range(profile: &Profile, steps: Option<Range<usize>>) -> Range<usize> {
    let n = profile.len();
    match steps {
        None => 0..n,
        Some(r) => r.start.min(n)..r.end.min(n).max(r.start.min(n)),
    }
}

fn failed(row: usize, out: Option<&Outcome>, error: String) -> StepResult {
    StepResult {
        row,
        converged: false,
        iterations: out.map_or(0, |o| o.iterations),
        max_mismatch_pu: out.map_or(f64::NAN, Outcome::max_mismatch_pu),
        state: None,
        error: Some(error),
    }
}

/// Solves row `r` in its chunk's slots.
fn solve_step(plan: &Plan<'_>, slots: &mut [Option<Slot>], r: usize) -> StepResult {
    let k = plan.key_of_row[r];
    let built = match &plan.built[k] {
        Ok(b) => b,
        Err(e) => return failed(r, None, e.clone()),
    };
    let opts = &plan.options.solve;
    let slot = slots[k].get_or_insert_with(|| {
        let problem = built.problem.clone();
        let ws = problem.workspace(opts.solver);
        Slot {
            problem,
            ws,
            last: None,
            scratch: Scratch::default(),
        }
    });
    let row = plan.profile.row(r).unwrap_or(&[]);
    let val = |c: usize| row.get(c).copied().unwrap_or(f64::NAN);
    for bp in &plan.buses {
        if !built.bus_on[bp.bus] {
            continue;
        }
        let setting = match bp.base {
            PuBus::P { p_pu } => PuBus::P {
                p_pu: bp.p_col.map_or(p_pu, val),
            },
            PuBus::Slack { v_pu } => PuBus::Slack {
                v_pu: bp.v_col.map_or(v_pu, val),
            },
            PuBus::Droop {
                v_set_pu,
                p_set_pu,
                k_pu,
                deadband_pu,
            } => PuBus::Droop {
                v_set_pu: bp.v_col.map_or(v_set_pu, val),
                p_set_pu: bp.p_col.map_or(p_set_pu, val),
                k_pu,
                deadband_pu,
            },
        };
        if let Err(e) = slot.problem.set_bus(BusIx(bp.bus), setting) {
            return failed(
                r,
                None,
                format!("cannot set bus \"{}\": {e}", esc(&built.grid.buses()[bp.bus].id)),
            );
        }
    }
    for &(e, c) in &plan.pfc_cols {
        let result = match slot.problem.network().pfcs.get(e).map(|p| p.control) {
            Some(PuPfcControl::Power { .. } | PuPfcControl::Current { .. }) => {
                slot.problem.set_pfc_target(PfcIx(e), val(c))
            }
            Some(PuPfcControl::Fixed { .. }) => slot.problem.set_pfc_ratio(PfcIx(e), val(c)),
            _ => Ok(()), // out of service (or at a bus out of service): nothing to set
        };
        if let Err(err) = result {
            return failed(
                r,
                None,
                format!("cannot set pfc \"{}\": {err}", esc(&built.grid.pfcs()[e].id)),
            );
        }
    }
    let Slot {
        problem,
        ws,
        last,
        scratch,
    } = slot;
    let mut converged = false;
    if plan.options.warm_start {
        if let Some(x0) = last.as_deref() {
            converged = problem.solve_from_in(ws, x0, opts).is_ok_and(Outcome::converged);
        }
    }
    if !converged {
        converged = problem.solve_in(ws, opts).converged();
    }
    let out = ws.outcome();
    if !converged {
        *last = None;
        // A target beyond a PFC's or DC/DC converter's limits: the full solve holds it at the
        // binding limit (unless strict limits are asked for), as `hvdcflow solve` does.
        if matches!(out.termination, Termination::TargetOutOfReach { .. }) && !opts.strict_limits {
            if let Some(held) = solve_held(plan, built, row, r) {
                return held;
            }
        }
        return failed(r, Some(out), describe(&built.grid, out));
    }
    match last {
        Some(x) => {
            x.clear();
            x.extend_from_slice(&out.x);
        }
        None => *last = Some(out.x.clone()),
    }
    let state = step_state(&built.grid, problem, out, scratch);
    if let Some(bad) = non_finite(&state) {
        *last = None;
        return failed(r, Some(out), format!("a result is not finite ({bad})"));
    }
    StepResult {
        row: r,
        converged: true,
        iterations: out.iterations,
        max_mismatch_pu: out.max_mismatch_pu(),
        state: Some(state),
        error: None,
    }
}

/// The step's grid (its outages and set-points) solved by [`crate::solve`], which holds targets
/// beyond a limit at the limit; `None` when that fails too.
fn solve_held(plan: &Plan<'_>, built: &Built, row: &[f64], r: usize) -> Option<StepResult> {
    let grid = &built.grid;
    let base = grid.bases();
    let (name, bases, mut buses, lines, mut pfcs, dcdcs) = grid.clone().into_all_parts();
    for (c, t) in plan.profile.targets.iter().enumerate() {
        let x = *row.get(c)?;
        match *t {
            Target::BusP(k) => {
                if let BusKind::P { p_mw } = &mut buses[k].kind {
                    *p_mw = base.p_to_mw(x);
                }
            }
            Target::SlackV(k) => {
                if let BusKind::Slack { v_pu } = &mut buses[k].kind {
                    *v_pu = x;
                }
            }
            Target::DroopP(k) => {
                if let BusKind::Droop { p_set_mw, .. } = &mut buses[k].kind {
                    *p_set_mw = base.p_to_mw(x);
                }
            }
            Target::DroopV(k) => {
                if let BusKind::Droop { v_set_pu, .. } = &mut buses[k].kind {
                    *v_set_pu = x;
                }
            }
            Target::PfcTarget(e) => {
                if let PfcMode::Power { p_target_mw } = &mut pfcs[e].mode {
                    *p_target_mw = base.p_to_mw(x);
                }
            }
            Target::PfcCurrent(e) => {
                if let PfcMode::Current { i_target_ka } = &mut pfcs[e].mode {
                    *i_target_ka = x / current_scale(grid, e);
                }
            }
            Target::PfcRatio(e) => pfcs[e].n_h = x,
            Target::InService(_) => {}
        }
    }
    let g = Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).ok()?;
    let pf = crate::solve(&g, &plan.options.solve).ok()?;
    let state = StepState {
        losses_mw: pf.losses_mw,
        bus_v_pu: pf.buses.iter().map(|b| b.v_pu).collect(),
        bus_p_mw: pf.buses.iter().map(|b| b.p_mw).collect(),
        line_p_from_mw: pf.lines.iter().map(|l| l.p_from_mw).collect(),
        line_p_to_mw: pf.lines.iter().map(|l| l.p_to_mw).collect(),
        line_loading_percent: pf.lines.iter().map(|l| l.loading_percent).collect(),
        pfc_n_h: pf.pfcs.iter().map(|p| p.n_h).collect(),
        pfc_p_mw: pf.pfcs.iter().map(|p| p.p_mw).collect(),
        pfc_converter_mw: pf.pfcs.iter().map(|p| p.converter_mw).collect(),
        pfc_target_met: pf.pfcs.iter().map(|p| p.target_met).collect(),
        violations: pf.violations.len(),
    };
    Some(StepResult {
        row: r,
        converged: true,
        iterations: pf.iterations,
        max_mismatch_pu: pf.max_mismatch_pu,
        state: Some(state),
        error: None,
    })
}

fn non_finite(s: &StepState) -> Option<&'static str> {
    let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !s.losses_mw.is_finite() {
        Some("losses_mw")
    } else if !all(&s.bus_v_pu) || !all(&s.bus_p_mw) {
        Some("a bus")
    } else if !all(&s.line_p_from_mw)
        || !all(&s.line_p_to_mw)
        || s.line_loading_percent.iter().flatten().any(|x| !x.is_finite())
    {
        Some("a line")
    } else if !all(&s.pfc_n_h) || !all(&s.pfc_p_mw) || !all(&s.pfc_converter_mw) {
        Some("a pfc")
    } else {
        None
    }
}

/// The state of a converged outcome, as the full report computes it (`report.rs`), restricted to
/// the columns of the time series.
fn step_state(grid: &Grid, problem: &Problem, out: &Outcome, scratch: &mut Scratch) -> StepState {
    let net = problem.network();
    let layout = problem.layout();
    let b = &net.bases;
    let v = &out.v_pu;
    let n = net.n_bus();
    let Scratch {
        cur,
        size,
        p_calc,
        p_ext,
        through,
    } = scratch;
    for buf in [&mut *cur, &mut *size] {
        buf.clear();
        buf.resize(n, 0.0);
    }
    net.g.current_into(v, cur, size);
    p_calc.clear();
    p_calc.extend((0..n).map(|i| v[i] * cur[i]));
    p_ext.clear();
    p_ext.extend((0..n).map(|i| net.buses[i].scheduled(v[i]).0));
    for (gi, g) in layout.groups.iter().enumerate() {
        if g.fixed_v_pu.is_some() {
            let r = g.root.0;
            let members = layout.members(gi);
            p_ext[r] = members.iter().map(|m| p_calc[m.0]).sum::<f64>()
                - members
                    .iter()
                    .filter(|m| m.0 != r)
                    .map(|m| p_ext[m.0])
                    .sum::<f64>();
        }
    }
    through.clear();
    through.extend((0..n).map(|c| p_calc[c] - p_ext[c]));
    for &c in layout.order.iter().rev() {
        if let Some(t) = layout.parent[c.0] {
            through[t.parent.0] += through[c.0];
        }
    }
    // Limit violations, as the full report counts them (`report.rs`).
    let mut violations = 0usize;
    for (k, _) in grid.buses().iter().enumerate().filter(|(_, bus)| bus.in_service) {
        let (lo, hi) = grid.bus_voltage_limits(k);
        violations += usize::from(v[k] < lo || v[k] > hi);
    }
    let mut losses_pu = 0.0;
    let nl = net.lines.len();
    let (mut pf_mw, mut pt_mw, mut loading) = (
        Vec::with_capacity(nl),
        Vec::with_capacity(nl),
        Vec::with_capacity(nl),
    );
    for (line, l) in grid.lines().iter().zip(&net.lines) {
        let (vf, vt) = (v[l.from.0], v[l.to.0]);
        let (pf, pt) = (l.p_into(vf, vt), l.p_into(vt, vf));
        losses_pu += pf + pt;
        let i_base_ka = b.power_mw / net.v_base_kv[l.from.0];
        let i_ka = (vf - vt) * l.g_series_pu / f64::from(l.circuits) * i_base_ka;
        let (pf, pt) = (b.p_to_mw(pf), b.p_to_mw(pt));
        if grid.line_active(line) {
            violations += usize::from(line.rated_current_ka.is_some_and(|r| i_ka.abs() > r));
            violations += usize::from(line.rating_mw.is_some_and(|r| pf.abs().max(pt.abs()) > r));
        }
        pf_mw.push(pf);
        pt_mw.push(pt);
        loading.push(line.rated_current_ka.map(|r| i_ka.abs() / r * 100.0));
    }
    let np = grid.pfcs().len();
    let (mut nh, mut pp, mut conv, mut met) = (
        Vec::with_capacity(np),
        Vec::with_capacity(np),
        Vec::with_capacity(np),
        Vec::with_capacity(np),
    );
    // Device power input → output: what the side away from the group root draws.
    let p_in_to_out = |e: usize| {
        let p = &net.pfcs[e];
        if p.control == PuPfcControl::Out {
            0.0
        } else if layout.far_terminal(net, PfcIx(e)) == p.output {
            through[p.output.0]
        } else {
            -through[p.input.0]
        }
    };
    for (e, pfc) in grid.pfcs().iter().enumerate() {
        let n_e = out.n_h.get(e).copied().unwrap_or(f64::NAN);
        let p_io = p_in_to_out(e);
        let converter_mw = b.p_to_mw((n_e / (1.0 + n_e) * p_io).abs());
        if grid.pfc_active(pfc) {
            violations += usize::from(pfc.rating_mw.is_some_and(|r| converter_mw > r * (1.0 + 1e-6)));
        }
        nh.push(n_e);
        pp.push(b.p_to_mw(-p_io));
        conv.push(converter_mw);
        // This path solved every target (one beyond a limit is held by `solve_held`).
        met.push(pfc.mode.is_controlling().then_some(true));
    }
    for (k, d) in grid.dcdcs().iter().enumerate() {
        if grid.dcdc_active(d) {
            let p_mw = b.p_to_mw(p_in_to_out(net.n_pfc + k));
            violations += usize::from(d.rating_mw.is_some_and(|r| p_mw.abs() > r));
        }
    }
    StepState {
        losses_mw: b.p_to_mw(losses_pu),
        bus_v_pu: v.clone(),
        bus_p_mw: p_ext.iter().map(|&p| b.p_to_mw(p)).collect(),
        line_p_from_mw: pf_mw,
        line_p_to_mw: pt_mw,
        line_loading_percent: loading,
        pfc_n_h: nh,
        pfc_p_mw: pp,
        pfc_converter_mw: conv,
        pfc_target_met: met,
        violations,
    }
}

/// Quotes a CSV field when needed (RFC 4180).
fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The output columns, in the contract's order.
pub fn columns(grid: &Grid) -> Vec<String> {
    let mut h: Vec<String> = ["step", "converged", "iterations", "max_mismatch_pu", "losses_mw"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for bus in grid.buses() {
        h.push(format!("{}.v_pu", bus.id));
        h.push(format!("{}.p_mw", bus.id));
    }
    for l in grid.lines() {
        for f in ["p_from_mw", "p_to_mw", "loading_percent"] {
            h.push(format!("{}.{f}", l.id));
        }
    }
    for p in grid.pfcs() {
        for f in ["n_h", "p_mw", "converter_mw", "target_met"] {
            h.push(format!("{}.{f}", p.id));
        }
    }
    h.push("violations".into());
    h
}

/// The output CSV: the header row (when `header`) and one row per result, every row with the
/// same number of fields. A failed step has `converged = false`, its iterations and mismatch, and
/// empty state cells.
pub fn to_csv(grid: &Grid, profile: &Profile, results: &[StepResult], header: bool) -> String {
    let cols = columns(grid);
    let mut out = String::with_capacity(results.len() * cols.len() * 12 + 256);
    if header {
        let h: Vec<String> = cols.iter().map(|c| quote(c)).collect();
        out.push_str(&h.join(","));
        out.push('\n');
    }
    // Every field after the mismatch: losses_mw and the state.
    let state_cells = cols.len() - 4;
    for r in results {
        use std::fmt::Write;
        let label = profile.labels.get(r.row).map(String::as_str).unwrap_or("");
        let _ = write!(out, "{},{},{},", quote(label), r.converged, r.iterations);
        if r.max_mismatch_pu.is_finite() {
            let _ = write!(out, "{}", r.max_mismatch_pu);
        }
        match &r.state {
            None => {
                for _ in 0..state_cells {
                    out.push(',');
                }
            }
            Some(s) => {
                let _ = write!(out, ",{}", s.losses_mw);
                for (v, p) in s.bus_v_pu.iter().zip(&s.bus_p_mw) {
                    let _ = write!(out, ",{v},{p}");
                }
                for k in 0..s.line_p_from_mw.len() {
                    let _ = write!(out, ",{},{},", s.line_p_from_mw[k], s.line_p_to_mw[k]);
                    if let Some(x) = s.line_loading_percent[k] {
                        let _ = write!(out, "{x}");
                    }
                }
                for k in 0..s.pfc_n_h.len() {
                    let _ = write!(
                        out,
                        ",{},{},{},",
                        s.pfc_n_h[k], s.pfc_p_mw[k], s.pfc_converter_mw[k]
                    );
                    if let Some(m) = s.pfc_target_met[k] {
                        let _ = write!(out, "{m}");
                    }
                }
                let _ = write!(out, ",{}", s.violations);
            }
        }
        out.push('\n');
    }
    out
}

/// Columns of [`summary_csv`].
pub const SUMMARY_HEADER: &str = "case,profile,steps,converged_steps,failed_steps,total_iterations,max_iterations,worst_mismatch_pu,mean_losses_mw,max_losses_mw,first_failed_step";

/// One-row summary of a run: `case,profile,steps,converged_steps,failed_steps,total_iterations,
/// max_iterations,worst_mismatch_pu,mean_losses_mw,max_losses_mw,first_failed_step` (the last
/// empty when every step converged; mismatch and losses over the converged steps).
pub fn summary_csv(grid: &Grid, profile: &Profile, results: &[StepResult]) -> String {
    let ok: Vec<&StepResult> = results.iter().filter(|r| r.converged).collect();
    let losses: Vec<f64> = ok
        .iter()
        .filter_map(|r| r.state.as_ref().map(|s| s.losses_mw))
        .collect();
    let opt = |x: Option<f64>| x.map(|x| x.to_string()).unwrap_or_default();
    let mean = (!losses.is_empty()).then(|| losses.iter().sum::<f64>() / losses.len() as f64);
    let max_loss = losses.iter().copied().reduce(f64::max);
    let worst = ok.iter().map(|r| r.max_mismatch_pu).reduce(f64::max);
    let first_failed = results
        .iter()
        .find(|r| !r.converged)
        .and_then(|r| profile.labels.get(r.row))
        .map(|l| quote(l))
        .unwrap_or_default();
    format!(
        "{SUMMARY_HEADER}\n{},{},{},{},{},{},{},{},{},{},{}\n",
        quote(grid.name()),
        quote(profile.name()),
        results.len(),
        ok.len(),
        results.len() - ok.len(),
        results.iter().map(|r| r.iterations).sum::<usize>(),
        results.iter().map(|r| r.iterations).max().unwrap_or(0),
        opt(worst),
        opt(mean),
        opt(max_loss),
        first_failed
    )
}
