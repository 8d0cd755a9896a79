//! Time-series profiles: a CSV file whose rows override set-points (and outages) of a case.
//!
//! The first column is `step`, a label copied to the output unchanged. Every other column is
//! named `<element id>.<field>` and overrides that case-file field of that element for the row:
//!
//! | element | fields |
//! |---|---|
//! | P bus | `p_mw` or `p_pu` |
//! | droop bus | `p_set_mw` or `p_set_pu`, `v_set_pu` |
//! | slack bus | `v_pu` |
//! | PFC in power mode | `p_target_mw` or `p_target_pu` |
//! | PFC in current mode | `i_target_ka` (per circuit, into the controlled line's `at` end) |
//! | PFC in fixed mode | `n_h` |
//! | DC/DC converter in power mode | `p_mw` or `p_pu` (input → output) |
//! | any bus, line, PFC or DC/DC converter | `in_service` (`0` or `1`) |
//!
//! An empty cell keeps the case value. Values are kept as written, in the column's unit; each
//! column becomes a [`SetPoint`] ([`Target::set_point`]), which the solve layer converts to per
//! unit. Every error — an unknown element or field, a field the element's type does not have, a
//! column given twice (also in both unit forms), a value that does not parse or is outside the case
//! file's bounds, a row with the wrong number of cells — is found by [`Profile::parse`] before
//! anything is solved and names the line, the column and the value.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use crate::error::esc;
use crate::io::csv::records;
use crate::io::read::{display_name, read_bytes, read_capped, utf8, ReadError, MAX_FILE_BYTES};
use crate::model::ids::{BusIx, DcdcIx, ElementIx, PfcIx};
use crate::model::{BusKind, DcdcMode, Grid, PfcMode};
use crate::solve::{Power, SetPoint};
use crate::units::{MAX_P_PU, MAX_V_PU, MIN_V_PU};

/// Largest profile file read, bytes (as for case files).
pub const MAX_PROFILE_BYTES: u64 = MAX_FILE_BYTES;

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

/// The unit a power column is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PowerUnit {
    /// `_mw`.
    Mw,
    /// `_pu`.
    Pu,
}

impl PowerUnit {
    fn of(field: &str) -> PowerUnit {
        if field.ends_with("_mw") {
            PowerUnit::Mw
        } else {
            PowerUnit::Pu
        }
    }

    fn power(self, x: f64) -> Power {
        match self {
            PowerUnit::Mw => Power::Mw(x),
            PowerUnit::Pu => Power::Pu(x),
        }
    }
}

/// What a profile column overrides, with the unit its values are written in.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Target {
    /// A P bus's injection.
    BusP(BusIx, PowerUnit),
    /// A slack bus's voltage, pu.
    SlackV(BusIx),
    /// A droop bus's `P_set`.
    DroopP(BusIx, PowerUnit),
    /// A droop bus's `V_set`, pu.
    DroopV(BusIx),
    /// A power-mode PFC's target.
    PfcTarget(PfcIx, PowerUnit),
    /// A current-mode PFC's target, kA per circuit.
    PfcCurrent(PfcIx),
    /// A fixed-mode PFC's ratio.
    PfcRatio(PfcIx),
    /// A power-mode DC/DC converter's set-point, input → output.
    DcdcPower(DcdcIx, PowerUnit),
    /// An element in service (1) or out (0).
    InService(ElementIx),
}

impl Target {
    /// The set-point a value of this column gives (`None` for `in_service`, which is an outage,
    /// not a set-point).
    pub fn set_point(&self, value: f64) -> Option<SetPoint> {
        Some(match *self {
            Target::BusP(bus, u) => SetPoint::BusP {
                bus,
                p: u.power(value),
            },
            Target::SlackV(bus) => SetPoint::SlackV { bus, v_pu: value },
            Target::DroopP(bus, u) => SetPoint::DroopP {
                bus,
                p: u.power(value),
            },
            Target::DroopV(bus) => SetPoint::DroopV { bus, v_pu: value },
            Target::PfcTarget(pfc, u) => SetPoint::PfcTarget {
                pfc,
                p: u.power(value),
            },
            Target::PfcCurrent(pfc) => SetPoint::PfcCurrent { pfc, i_ka: value },
            Target::PfcRatio(pfc) => SetPoint::PfcRatio { pfc, n_h: value },
            Target::DcdcPower(dcdc, u) => SetPoint::DcdcPower {
                dcdc,
                p: u.power(value),
            },
            Target::InService(_) => return None,
        })
    }

    /// The column's name, `<element id>.<field>` as a profile (or a scenario) writes it: the
    /// inverse of the column parse, so that logs and messages name a set-point as the user gave it.
    ///
    /// ```
    /// use hvdcflow::io::profile::{PowerUnit, Target};
    /// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
    /// let bus = grid.bus_index("Bb-D1").unwrap();
    /// assert_eq!(Target::BusP(bus, PowerUnit::Pu).column(&grid), "Bb-D1.p_pu");
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn column(&self, grid: &Grid) -> String {
        let unit = |u: PowerUnit| match u {
            PowerUnit::Mw => "mw",
            PowerUnit::Pu => "pu",
        };
        let (id, field) = match *self {
            Target::BusP(b, u) => (&grid.bus(b).id, format!("p_{}", unit(u))),
            Target::SlackV(b) => (&grid.bus(b).id, "v_pu".to_string()),
            Target::DroopP(b, u) => (&grid.bus(b).id, format!("p_set_{}", unit(u))),
            Target::DroopV(b) => (&grid.bus(b).id, "v_set_pu".to_string()),
            Target::PfcTarget(p, u) => (&grid.pfc(p).id, format!("p_target_{}", unit(u))),
            Target::PfcCurrent(p) => (&grid.pfc(p).id, "i_target_ka".to_string()),
            Target::PfcRatio(p) => (&grid.pfc(p).id, "n_h".to_string()),
            Target::DcdcPower(d, u) => (&grid.dcdc(d).id, format!("p_{}", unit(u))),
            Target::InService(e) => (
                match e {
                    ElementIx::Bus(b) => &grid.bus(b).id,
                    ElementIx::Line(l) => &grid.line(l).id,
                    ElementIx::Pfc(p) => &grid.pfc(p).id,
                    ElementIx::Dcdc(d) => &grid.dcdc(d).id,
                },
                "in_service".to_string(),
            ),
        };
        format!("{id}.{field}")
    }

    /// The quantity the column sets, whatever its unit: two columns of one quantity are an error.
    pub(crate) fn quantity(&self) -> (u8, usize) {
        match *self {
            Target::BusP(b, _) => (0, b.0),
            Target::SlackV(b) => (1, b.0),
            Target::DroopP(b, _) => (2, b.0),
            Target::DroopV(b) => (3, b.0),
            Target::PfcTarget(p, _) => (4, p.0),
            Target::PfcCurrent(p) => (5, p.0),
            Target::PfcRatio(p) => (6, p.0),
            Target::DcdcPower(d, _) => (7, d.0),
            Target::InService(ElementIx::Bus(b)) => (8, b.0),
            Target::InService(ElementIx::Line(l)) => (9, l.0),
            Target::InService(ElementIx::Pfc(p)) => (10, p.0),
            Target::InService(ElementIx::Dcdc(d)) => (11, d.0),
        }
    }
}

/// A parsed profile, resolved against one grid: per row, one value per column as written (empty
/// cells hold the case value).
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

impl Profile {
    /// Reads and parses the profile at `path` (`-`: standard input; at most [`MAX_PROFILE_BYTES`],
    /// UTF-8).
    pub fn load(path: impl AsRef<Path>, grid: &Grid) -> Result<Profile, ProfileError> {
        let path = path.as_ref();
        let name = display_name(path);
        let text = text_of(read_bytes(path), &name)?;
        Self::parse(&text, &name, grid)
    }

    /// Reads and parses a profile from `reader` (at most [`MAX_PROFILE_BYTES`], UTF-8), naming it
    /// `name` in messages.
    pub fn read(reader: impl Read, name: &str, grid: &Grid) -> Result<Profile, ProfileError> {
        let text = text_of(read_capped(reader), name)?;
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
        let mut seen: BTreeMap<(u8, usize), String> = BTreeMap::new();
        for h in &header[1..] {
            let h = h.trim();
            let bad = |m: String| err(Some(hline), Some(h), None, m);
            let Some((id, field)) = h.rsplit_once('.') else {
                return Err(bad("a column must be named `<element id>.<field>`".into()));
            };
            let (target, default) = resolve_target(grid, id, field).map_err(bad)?;
            // One column per quantity: `p_mw` and `p_pu` of one bus are the same quantity.
            if let Some(prev) = seen.insert(target.quantity(), h.to_string()) {
                return Err(bad(format!(
                    "overrides the same quantity as column \"{}\"",
                    esc(&prev)
                )));
            }
            targets.push(target);
            defaults.push(default);
        }
        let s_base = grid.bases().power_mw;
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
                let target = targets[k];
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
                let in_pu = |u: PowerUnit| match u {
                    PowerUnit::Mw => x / s_base,
                    PowerUnit::Pu => x,
                };
                match target {
                    Target::BusP(_, u)
                    | Target::DroopP(_, u)
                    | Target::PfcTarget(_, u)
                    | Target::DcdcPower(_, u) => {
                        let v = in_pu(u);
                        if v.abs() > MAX_P_PU || !v.is_finite() {
                            return Err(bad("beyond 1e6 pu in magnitude"));
                        }
                    }
                    Target::PfcCurrent(_) => {
                        if x.abs() > 1e6 {
                            return Err(bad("beyond ±1e6 kA"));
                        }
                    }
                    Target::SlackV(_) | Target::DroopV(_) => {
                        if !(MIN_V_PU..=MAX_V_PU).contains(&x) {
                            return Err(bad("a voltage set-point must be within 0.01..=10 pu"));
                        }
                    }
                    Target::PfcRatio(e) => {
                        let max = grid.pfc(e).n_h_max;
                        if x <= -1.0 || x.abs() > max || x < grid.pfc(e).n_h_lower() {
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
                        if x != 0.0 && x != 1.0 {
                            return Err(bad("in_service must be 0 or 1"));
                        }
                    }
                }
                values.push(x);
            }
        }
        Ok(Profile {
            name: name.to_string(),
            shape: shape(grid),
            headers: header[1..].iter().map(|h| h.trim().to_string()).collect(),
            targets,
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

    /// The values of row `row`, one per column, as written (in the column's unit; 0/1 for
    /// `in_service`).
    pub fn row(&self, row: usize) -> Option<&[f64]> {
        let n = self.targets.len();
        self.values.get(row * n..(row + 1) * n)
    }

    /// True when the profile was parsed against a grid with `grid`'s element counts.
    pub fn fits(&self, grid: &Grid) -> bool {
        self.shape == shape(grid)
    }
}

/// The text of a read, or the profile error naming `name`.
fn text_of(bytes: Result<Vec<u8>, ReadError>, name: &str) -> Result<String, ProfileError> {
    let fail = |line: Option<usize>, message: String| ProfileError {
        file: name.to_string(),
        line,
        column: None,
        value: None,
        message,
    };
    let bytes = bytes.map_err(|e| match e {
        ReadError::Io(e) => fail(None, format!("cannot read it: {e}")),
        ReadError::TooLarge => fail(None, format!("larger than the {MAX_PROFILE_BYTES}-byte limit")),
    })?;
    utf8(bytes).map_err(|e| {
        fail(
            Some(e.line),
            format!("not UTF-8 (first invalid byte at offset {})", e.offset),
        )
    })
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

/// Resolves `<id>.<field>` against the grid: what it sets and the case value, in the column's
/// unit (the time-series profile's columns and the dynamic scenarios' `set` keys).
pub fn resolve_target(grid: &Grid, id: &str, field: &str) -> Result<(Target, f64), String> {
    let b = grid.bases();
    let unit = PowerUnit::of(field);
    let in_unit = |p_mw: f64| match unit {
        PowerUnit::Mw => p_mw,
        PowerUnit::Pu => b.p_to_pu(p_mw),
    };
    let bus = grid.bus_index(id);
    let pfc = grid.pfc_index(id);
    let dcdc = grid.dcdc_index(id);
    if field == "in_service" {
        let mut found = Vec::new();
        if let Some(k) = bus {
            found.push((ElementIx::Bus(k), grid.bus(k).in_service));
        }
        if let Some(k) = grid.line_index(id) {
            found.push((ElementIx::Line(k), grid.line(k).in_service));
        }
        if let Some(k) = pfc {
            found.push((ElementIx::Pfc(k), grid.pfc(k).in_service));
        }
        if let Some(k) = dcdc {
            found.push((ElementIx::Dcdc(k), grid.dcdc(k).in_service));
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
        let kind = &grid.bus(k).kind;
        let wrong = |need: &str| {
            Err(format!(
                "`{}` applies to {need} buses; bus \"{}\" is a {} bus",
                esc(field),
                esc(id),
                kind.keyword()
            ))
        };
        return match (field, kind) {
            ("p_mw" | "p_pu", BusKind::P { p_mw }) => Ok((Target::BusP(k, unit), in_unit(*p_mw))),
            ("p_mw" | "p_pu", _) => wrong("P"),
            ("v_pu", BusKind::Slack { v_pu }) => Ok((Target::SlackV(k), *v_pu)),
            ("v_pu", _) => wrong("slack"),
            ("p_set_mw" | "p_set_pu", BusKind::Droop { p_set_mw, .. }) => {
                Ok((Target::DroopP(k, unit), in_unit(*p_set_mw)))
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
        let p = grid.pfc(k);
        return match (field, p.mode) {
            ("p_target_mw" | "p_target_pu", PfcMode::Power { p_target_mw }) => {
                Ok((Target::PfcTarget(k, unit), in_unit(p_target_mw)))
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
    if let Some(k) = dcdc {
        let d = grid.dcdc(k);
        return match (field, d.mode) {
            ("p_mw" | "p_pu", DcdcMode::Power { p_mw }) => Ok((Target::DcdcPower(k, unit), in_unit(p_mw))),
            ("p_mw" | "p_pu", DcdcMode::Fixed) => Err(format!(
                "`{}` applies to a dcdc in power mode; dcdc \"{}\" is fixed",
                esc(field),
                esc(id)
            )),
            _ => Err(format!(
                "unknown dcdc field `{}` (p_mw, p_pu, in_service)",
                esc(field)
            )),
        };
    }
    if grid.line_index(id).is_some() {
        return Err(format!(
            "unknown field `{}` for \"{}\" (only in_service can be given for lines and dcdcs)",
            esc(field),
            esc(id)
        ));
    }
    Err(format!("no element of the case has the id \"{}\"", esc(id)))
}
