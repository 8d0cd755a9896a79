//! The mapping of a parsed MATACDC case onto hvdcflow's model ([`import`], [`load_matacdc`]).

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::parse::{parse, Parsed, Val};
use super::MatacdcError;
use crate::error::{esc, num};
use crate::io::read::{display_name, read_bytes, windows_1252, ReadError};
use crate::model::{Bus, BusKind, Grid, Line, Resistance};
use crate::units::{Bases, Configuration};

/// Options of [`import`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImportOptions {
    /// Apply MATACDC's converter loss model `P_loss = a + b·I + c·I²` to constant-P converters
    /// at their AC set-point (default: neglect converter losses, DC power = −P_g).
    pub converter_losses: bool,
}

/// The result of [`import`]: the grid and what the mapping estimated or dropped.
#[derive(Debug, Clone)]
pub struct Import {
    /// The grid.
    pub grid: Grid,
    /// One line per estimate or dropped datum.
    pub warnings: Vec<String>,
}

const BUSDC_NAMES: [&str; 9] = [
    "BUSDC_I",
    "BUSAC_I",
    "GRIDDC",
    "PDC",
    "VDC",
    "BASE_KVDC",
    "VDCMAX",
    "VDCMIN",
    "CDC",
];
const CONVDC_NAMES: [&str; 24] = [
    "CONV_BUS",
    "CONVTYPE_DC",
    "CONVTYPE_AC",
    "P_g",
    "Q_g",
    "Vtar",
    "rtf",
    "xtf",
    "bf",
    "rc",
    "xc",
    "basekVac",
    "Vmmax",
    "Vmmin",
    "Imax",
    "status",
    "LossA",
    "LossB",
    "LossCrec",
    "LossCinv",
    "DROOP",
    "PDCSET",
    "VDCSET",
    "DVDCSET",
];
const BRANCHDC_NAMES: [&str; 9] = [
    "F_BUSDC", "T_BUSDC", "r", "l", "c", "rateA", "rateB", "rateC", "status",
];

/// The largest bus number: 2^53, the largest whole number below which every whole number is a
/// double.
const MAX_BUS_NUMBER: u128 = 1 << 53;

/// The value of a number written in decimal (`12`, `+12`, `12.000`, `1.2e1`, `-0`) when it is a
/// whole number that is not negative, else `None` (a fraction, a negative number, not a decimal);
/// `u128::MAX` for one too large for `u128`.
fn whole_number(text: &str) -> Option<u128> {
    let t = text.strip_prefix('+').unwrap_or(text);
    let (negative, t) = match t.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, t),
    };
    let (mantissa, exp) = match t.find(['e', 'E']) {
        Some(k) => (&t[..k], t[k + 1..].parse::<i64>().ok()?),
        None => (t, 0),
    };
    let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let mut digits = format!("{int}{frac}");
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    // value = digits · 10^e
    let mut e = exp.checked_sub(i64::try_from(frac.len()).ok()?)?;
    while e < 0 && digits.ends_with('0') {
        digits.pop();
        e += 1;
    }
    let digits = digits.trim_start_matches('0');
    if digits.is_empty() {
        return Some(0);
    }
    if e < 0 || negative {
        return None;
    }
    if digits.len() as i64 + e > 39 {
        return Some(u128::MAX);
    }
    let n: u128 = digits.parse().ok()?;
    Some(
        u32::try_from(e)
            .ok()
            .and_then(|e| 10u128.checked_pow(e))
            .and_then(|p| n.checked_mul(p))
            .unwrap_or(u128::MAX),
    )
}

/// One cell of a matrix, with what is needed to report it.
struct Cell<'a> {
    file: &'a str,
    matrix: &'static str,
    names: &'static [&'static str],
    row: usize,
    cells: &'a [Val],
}

impl Cell<'_> {
    fn get(&self, col: usize) -> f64 {
        self.cells[col - 1].0
    }
    fn err(&self, col: usize, requirement: impl Into<String>) -> MatacdcError {
        MatacdcError::BadValue {
            file: self.file.to_string(),
            line: self.cells[col - 1].1,
            matrix: self.matrix,
            row: self.row,
            column: col,
            name: self.names.get(col - 1).copied().unwrap_or("output"),
            value: self.cells[col - 1].0,
            requirement: requirement.into(),
        }
    }
    /// A bus number: a whole number from 1 to 2^53 as written (above 2^53 a double, which is
    /// what MATLAB and MATACDC hold, cannot tell a number from its neighbours: 2^53 + 1 reads as
    /// 2^53, so two such buses would merge).
    fn bus_number(&self, col: usize) -> Result<u64, MatacdcError> {
        let (_, line, written) = &self.cells[col - 1];
        let bad = |requirement: String| MatacdcError::BadNumber {
            file: self.file.to_string(),
            line: *line,
            matrix: self.matrix,
            row: self.row,
            column: col,
            name: self.names.get(col - 1).copied().unwrap_or("output"),
            written: written.as_str().into(),
            requirement: requirement.into(),
        };
        match whole_number(written) {
            Some(n) if (1..=MAX_BUS_NUMBER).contains(&n) => Ok(n as u64),
            Some(n) if n > MAX_BUS_NUMBER => Err(bad(format!(
                "a bus number above 2^53 = {MAX_BUS_NUMBER} is not exactly representable (MATLAB holds it as a double, {}, and would merge it with its neighbours); renumber the buses",
                num(self.get(col))
            ))),
            _ => Err(bad("must be a positive whole number (a bus number)".into())),
        }
    }
    fn positive(&self, col: usize) -> Result<f64, MatacdcError> {
        let x = self.get(col);
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(col, "must be positive"))
        }
    }
    fn status(&self, col: usize) -> Result<bool, MatacdcError> {
        match self.get(col) {
            1.0 => Ok(true),
            0.0 => Ok(false),
            _ => Err(self.err(col, "must be 1 (in service) or 0 (out of service)")),
        }
    }
}

fn rows_of<'a>(
    parsed: &'a Parsed,
    file: &'a str,
    matrix: &'static str,
    names: &'static [&'static str],
    required: usize,
) -> Result<Vec<Cell<'a>>, MatacdcError> {
    let m = parsed.matrices.get(matrix).ok_or(MatacdcError::Missing {
        file: file.to_string(),
        name: matrix,
    })?;
    m.rows
        .iter()
        .enumerate()
        .map(|(k, r)| {
            if r.len() < required {
                Err(MatacdcError::TooFewColumns {
                    file: file.to_string(),
                    line: r[0].1,
                    matrix,
                    row: k + 1,
                    found: r.len(),
                    required,
                })
            } else {
                Ok(Cell {
                    file,
                    matrix,
                    names,
                    row: k + 1,
                    cells: r,
                })
            }
        })
        .collect()
}

fn scalar(parsed: &Parsed, file: &str, name: &'static str) -> Result<(f64, usize), MatacdcError> {
    parsed.scalars.get(name).copied().ok_or(MatacdcError::Missing {
        file: file.to_string(),
        name,
    })
}

/// `x` snapped to the shortest decimal of at most 15 significant digits within 2 ulps of it: a
/// product or difference of numbers written with at most 15 digits comes out as a person would
/// write it (`0.007 · 100` is 0.7, not 0.7000000000000001); any other `x` is kept.
pub(super) fn tidy(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let below = f64::from_bits(x.abs().to_bits() - 1);
    let ulp = x.abs() - below;
    for digits in 1..=15 {
        let r: f64 = format!("{:.*e}", digits - 1, x).parse().unwrap_or(f64::NAN);
        if r.is_finite() && (r - x).abs() <= 2.0 * ulp {
            return r;
        }
    }
    x
}

/// `a − b`, [`tidy`] when both are given (a bus's power less its busdc PDC).
fn difference(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 {
        a - b
    } else {
        tidy(a - b)
    }
}

/// What the comments of a case written by hvdcflow's export give back.
#[derive(Default)]
struct WrittenNames {
    /// The bus ids in busdc order (the `% bus number -> hvdcflow bus id` table).
    buses: Option<Vec<String>>,
    /// The line ids in branchdc order (the comment after each row).
    lines: Option<Vec<String>>,
    /// The case name (the first comment line).
    case: Option<String>,
}

/// An id read from a comment: non-empty, not blank, no control character.
fn id_ok(id: &str) -> bool {
    !id.trim().is_empty() && !id.chars().any(char::is_control)
}

/// True when every id is [`id_ok`] and no two are equal.
fn ids_ok(ids: &[String]) -> bool {
    let mut seen = HashSet::new();
    ids.iter().all(|id| id_ok(id) && seen.insert(id.as_str()))
}

/// The names that hvdcflow's export writes as comments, read back from a file that starts with
/// its `% Written by hvdcflow` line: the bus number → id table (used when it lists exactly the
/// busdc numbers), the id after each branchdc row (used when every row has one, all distinct) and
/// the case name. Anything that does not match is ignored, with a warning.
fn written_names(
    parsed: &Parsed,
    busdc: &[Cell],
    branchdc: &[Cell],
    warnings: &mut Vec<String>,
) -> WrittenNames {
    let mut out = WrittenNames::default();
    let Some((_, first)) = parsed
        .comments
        .iter()
        .find(|(_, c)| c.starts_with(" Written by hvdcflow"))
    else {
        return out;
    };
    if let Some(rest) = first.strip_prefix(" Written by hvdcflow from the case \"") {
        if let Some(k) = rest.rfind("\": DC grid only.") {
            out.case = Some(rest[..k].to_string());
        }
    }
    // The table: the comment lines right after its header.
    if let Some(h) = parsed
        .comments
        .iter()
        .position(|(_, c)| c == " bus number -> hvdcflow bus id")
    {
        let mut table: HashMap<u64, String> = HashMap::new();
        let mut line = parsed.comments[h].0;
        let mut consistent = true;
        for (l, c) in &parsed.comments[h + 1..] {
            let entry = c.strip_prefix("   ").and_then(|e| e.split_once(" -> "));
            let Some((n, id)) = entry.filter(|_| *l == line + 1) else {
                break;
            };
            line = *l;
            match n.parse::<u64>() {
                Ok(n) if table.insert(n, id.to_string()).is_none() => {}
                _ => consistent = false,
            }
        }
        let ids: Option<Vec<String>> = busdc
            .iter()
            // The numbers are checked whole numbers from 1 to 2^53.
            .map(|r| table.get(&(r.get(1) as u64)).cloned())
            .collect();
        match ids {
            Some(ids) if consistent && table.len() == busdc.len() && ids_ok(&ids) => out.buses = Some(ids),
            _ => warnings.push(
                "the `bus number -> hvdcflow bus id` table does not match the busdc bus numbers: ignored (the buses are named by their numbers)".into(),
            ),
        }
    }
    // Line ids: the comment on the line of each branchdc row's last value.
    let by_line: HashMap<usize, &str> = parsed.comments.iter().map(|(l, c)| (*l, c.as_str())).collect();
    let ids: Option<Vec<String>> = branchdc
        .iter()
        .map(|r| {
            let last = r.cells.last().map(|c| c.1)?;
            by_line
                .get(&last)
                .and_then(|c| c.strip_prefix(' '))
                .map(str::to_string)
        })
        .collect();
    match ids {
        Some(ids) if ids_ok(&ids) => out.lines = Some(ids),
        _ if branchdc.is_empty() => {}
        _ => warnings.push(
            "the line ids after the branchdc rows are missing or repeated: ignored (the lines are named F-T)"
                .into(),
        ),
    }
    out
}

/// Reads a MATACDC DC case from `text` (`file` names it in messages) and maps it onto a [`Grid`].
///
/// ```
/// use hvdcflow::io::matacdc::{import, ImportOptions};
/// let text = "function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = link
/// baseMVAac = 100; baseMVAdc = 100; pol = 2;
/// busdc = [ 1 1 1 0 1.0 320 1.1 0.9 0;
///           2 2 1 0 1.0 320 1.1 0.9 0 ];
/// convdc = [ 1 2 1 0 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0;
///            2 1 1 -50 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0 ];
/// branchdc = [ 1 2 0.05 0 0 100 100 100 1 ];";
/// let imported = import(text, "link.m", &ImportOptions::default())?;
/// let grid = &imported.grid;
/// assert_eq!(grid.buses()[1].id, "2");
/// assert_eq!(grid.buses()[0].base_voltage_kv, Some(640.0));
/// # Ok::<(), hvdcflow::io::matacdc::MatacdcError>(())
/// ```
pub fn import(text: &str, file: &str, options: &ImportOptions) -> Result<Import, MatacdcError> {
    let parsed = parse(text, file)?;
    let mut warnings = Vec::new();
    if !parsed.matrices.contains_key("busdc") {
        if parsed.ignored.iter().any(|n| n == "mpc.busdc") {
            return Err(MatacdcError::NotDcCase {
                file: file.to_string(),
                message: "this is a PowerModelsACDC-style case (it assigns `mpc.busdc`, whose convdc columns differ from MATACDC's); only a MATACDC DC case, which assigns busdc, convdc and branchdc, is read".into(),
            });
        }
        let ac: Vec<&str> = parsed
            .ignored
            .iter()
            .map(String::as_str)
            .filter(|n| {
                matches!(
                    *n,
                    "bus" | "gen" | "branch" | "mpc.bus" | "mpc.gen" | "mpc.branch"
                )
            })
            .collect();
        if !ac.is_empty() {
            return Err(MatacdcError::NotDcCase {
                file: file.to_string(),
                message: format!(
                    "this is an AC case (it assigns {} and no busdc); only the DC part (busdc, convdc, branchdc) is read: give the DC case file (MatACDC's Cases/PowerflowAC/ holds the AC ones, Cases/PowerflowDC/ the DC ones)",
                    ac.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                ),
            });
        }
    }
    let bad_scalar =
        |name: &'static str, (value, line): (f64, usize), requirement: &str| MatacdcError::BadValue {
            file: file.to_string(),
            line,
            matrix: "scalar",
            row: 0,
            column: 0,
            name,
            value,
            requirement: requirement.to_string(),
        };
    let mva_ac = scalar(&parsed, file, "baseMVAac")?;
    let mva_dc = scalar(&parsed, file, "baseMVAdc")?;
    let pol_s = scalar(&parsed, file, "pol")?;
    for (name, s) in [("baseMVAac", mva_ac), ("baseMVAdc", mva_dc)] {
        if s.0 <= 0.0 {
            return Err(bad_scalar(name, s, "must be positive"));
        }
    }
    let pol = match pol_s.0 {
        1.0 => 1.0,
        2.0 => 2.0,
        _ => return Err(bad_scalar("pol", pol_s, "must be 1 (monopole) or 2 (bipole)")),
    };
    let (mva_ac, mva_dc) = (mva_ac.0, mva_dc.0);
    let configuration = if pol == 2.0 {
        Configuration::Bipolar
    } else {
        Configuration::AsymmetricMonopole
    };
    if !parsed.ignored.is_empty() {
        warnings.push(format!(
            "ignored assignments not part of a MATACDC DC case: {}",
            parsed
                .ignored
                .iter()
                .map(|s| esc(s))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }

    let busdc = rows_of(&parsed, file, "busdc", &BUSDC_NAMES, 9)?;
    let convdc = rows_of(&parsed, file, "convdc", &CONVDC_NAMES, 20)?;
    let branchdc = rows_of(&parsed, file, "branchdc", &BRANCHDC_NAMES, 9)?;
    if busdc.is_empty() {
        return Err(MatacdcError::Syntax {
            file: file.to_string(),
            line: parsed.matrices.get("busdc").map_or(1, |m| m.line),
            message: "busdc has no rows: a case needs at least one DC bus".into(),
        });
    }

    // Buses: number → (index, base kV loop, PDC).
    let mut number_ix: HashMap<u64, usize> = HashMap::new();
    let mut buses: Vec<Bus> = Vec::with_capacity(busdc.len());
    let mut pdc: Vec<f64> = Vec::with_capacity(busdc.len());
    let mut vdc: Vec<f64> = Vec::with_capacity(busdc.len());
    let mut base_kv: Vec<f64> = Vec::with_capacity(busdc.len());
    let mut bands: Vec<Option<(f64, f64)>> = Vec::with_capacity(busdc.len());
    for row in &busdc {
        let n = row.bus_number(1)?;
        if number_ix.insert(n, buses.len()).is_some() {
            return Err(row.err(1, "is a bus number used by an earlier row"));
        }
        let base = row.positive(6)?;
        let v = row.positive(5)?;
        let (v_max, v_min) = (row.get(7), row.get(8));
        bands.push(if v_max == 0.0 && v_min == 0.0 {
            None
        } else if v_min <= 0.0 {
            return Err(row.err(8, "must be positive (or VDCMAX and VDCMIN both 0: no band)"));
        } else if v_max <= v_min {
            return Err(row.err(7, "must be above VDCMIN"));
        } else {
            Some((v_min, v_max))
        });
        buses.push(Bus {
            v_min_pu: None,
            v_max_pu: None,
            id: n.to_string(),
            kind: BusKind::P { p_mw: 0.0 },
            base_voltage_kv: Some(pol * base),
            in_service: true,
        });
        pdc.push(row.get(4));
        vdc.push(v);
        base_kv.push(pol * base);
    }
    // A case written by hvdcflow: its bus ids, line ids and case name, from its comments.
    let names = written_names(&parsed, &busdc, &branchdc, &mut warnings);
    if let Some(ids) = names.buses {
        for (bus, id) in buses.iter_mut().zip(ids) {
            bus.id = id;
        }
    }
    // Converters.
    let mut has_conv = vec![false; buses.len()];
    let mut kinds: Vec<Option<BusKind>> = vec![None; buses.len()];
    let mut any_const_p = false;
    let mut loss_total = 0.0;
    for row in &convdc {
        let n = row.bus_number(1)?;
        let Some(&b) = number_ix.get(&n) else {
            return Err(row.err(1, "is not a bus number of busdc"));
        };
        if std::mem::replace(&mut has_conv[b], true) {
            return Err(row.err(1, "has a second converter (one converter per DC bus)"));
        }
        let t = row.get(2);
        if !(t == 1.0 || t == 2.0 || t == 3.0) {
            return Err(row.err(2, "must be 1 (constant P), 2 (DC slack) or 3 (droop)"));
        }
        if !row.status(16)? {
            warnings.push(format!(
                "convdc row {}: the converter at bus {n} is out of service (status 0): bus {n} keeps only its busdc PDC",
                row.row
            ));
            continue;
        }
        let kind = if t == 2.0 {
            BusKind::Slack { v_pu: vdc[b] }
        } else if t == 1.0 {
            any_const_p = true;
            let p_g = row.get(4);
            let mut p = -p_g;
            if options.converter_losses {
                let q_g = row.get(5);
                let vtar = row.positive(6)?;
                let kv_ac = row.positive(12)?;
                // I in kA from the AC-side apparent power at the target voltage.
                let i_ka = (p_g * p_g + q_g * q_g).sqrt() / (3f64.sqrt() * vtar * kv_ac);
                let c = if p_g < 0.0 { row.get(19) } else { row.get(20) };
                let loss = row.get(17) + row.get(18) * i_ka + c * i_ka * i_ka;
                if !loss.is_finite() {
                    return Err(row.err(17, "gives a loss that is not a finite number"));
                }
                loss_total += loss;
                p -= loss;
            }
            BusKind::P { p_mw: p }
        } else {
            if row.cells.len() < 23 {
                return Err(MatacdcError::TooFewColumns {
                    file: file.to_string(),
                    line: row.cells[0].1,
                    matrix: "convdc",
                    row: row.row,
                    found: row.cells.len(),
                    required: 23,
                });
            }
            let droop = row.positive(21)?;
            let deadband = if row.cells.len() >= 24 { row.get(24) } else { 0.0 };
            if deadband < 0.0 {
                return Err(row.err(24, "must not be negative"));
            }
            let v_set = row.positive(23)?;
            BusKind::Droop {
                v_set_pu: v_set,
                // PDCSET is power taken out of the DC grid; PDC adds at the same bus below.
                p_set_mw: -row.get(22),
                // MATACDC: P_MW = -PDCSET - (V - V_ref) / DROOP, DROOP in pu voltage per MW.
                // The product's round-off is taken off (0.007 · 100 is 0.7000000000000001).
                droop_pu: if mva_dc == 1.0 {
                    droop
                } else {
                    tidy(droop * mva_dc)
                },
                deadband_pu: deadband,
            }
        };
        kinds[b] = Some(kind);
    }
    for (b, bus) in buses.iter_mut().enumerate() {
        let load = pdc[b];
        bus.kind = match kinds[b].take() {
            None => BusKind::P { p_mw: 0.0 - load },
            Some(BusKind::P { p_mw }) => BusKind::P {
                p_mw: difference(p_mw, load),
            },
            Some(BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            }) => BusKind::Droop {
                v_set_pu,
                p_set_mw: difference(p_set_mw, load),
                droop_pu,
                deadband_pu,
            },
            Some(slack) => slack,
        };
    }
    if any_const_p {
        warnings.push(if options.converter_losses {
            format!(
                "converter losses: MATACDC's P_loss = LossA + LossB·I + LossC·I² (MW, kV, Ω) applied at each constant-P converter's AC set-point, I = sqrt(P_g² + Q_g²) / (√3 · Vtar · basekVac) kA (the AC voltage approximated by Vtar), LossCrec for rectifiers (P_g < 0) and LossCinv for inverters; DC power = −P_g − P_loss; {} MW in all",
                num(loss_total)
            )
        } else {
            "converter losses neglected: the DC power of a constant-P converter is −P_g (use the converter-losses option for MATACDC's loss model at the AC set-point)".to_string()
        });
    }

    // Branches.
    let mut lines: Vec<Line> = Vec::with_capacity(branchdc.len());
    let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
    let mut ids: HashSet<String> = HashSet::new();
    for row in &branchdc {
        let f = row.bus_number(1)?;
        let t = row.bus_number(2)?;
        let (Some(&fb), Some(&tb)) = (number_ix.get(&f), number_ix.get(&t)) else {
            let col = if number_ix.contains_key(&f) { 2 } else { 1 };
            return Err(row.err(col, "is not a bus number of busdc"));
        };
        if f == t {
            return Err(row.err(2, "is the branch's from bus too"));
        }
        if base_kv[fb] != base_kv[tb] {
            return Err(row.err(
                2,
                format!(
                    "joins buses of different BASE_KVDC ({} kV and {} kV)",
                    num(base_kv[fb] / pol),
                    num(base_kv[tb] / pol)
                ),
            ));
        }
        let r = row.positive(3)?;
        let rate = row.get(6);
        if rate < 0.0 {
            return Err(row.err(6, "must not be negative (0: unrated)"));
        }
        let in_service = row.status(9)?;
        let count = seen.entry((f, t)).or_insert(0);
        *count += 1;
        let mut id = if *count == 1 {
            format!("{f}-{t}")
        } else {
            format!("{f}-{t}#{count}")
        };
        while !ids.insert(id.clone()) {
            id.push('\'');
        }
        lines.push(Line {
            rating_mw: None,
            id,
            from: buses[fb].id.clone(),
            to: buses[tb].id.clone(),
            kind: None,
            resistance: Resistance::PerUnit { r_pu: r / pol },
            length_km: None,
            circuits: 1,
            rated_current_ka: (rate > 0.0).then(|| rate / base_kv[fb]),
            g_us_per_km: 0.0,
            in_service,
        });
    }

    // Columns the model cannot use: one warning naming them.
    let present = |rows: &[Cell], col: usize| rows.iter().any(|r| r.cells.len() >= col);
    let mut dropped = vec![
        "busdc BUSAC_I (2), GRIDDC (3: the DC grids follow from the branches), VDC (5) of buses that are not DC slacks (initial values), CDC (9)".to_string(),
    ];
    if busdc.iter().any(|r| r.cells.len() > 9) {
        dropped.push("busdc columns 10 and above".into());
    }
    if !convdc.is_empty() {
        let mut c = "convdc CONVTYPE_AC (3), ".to_string();
        if options.converter_losses {
            c.push_str("rtf, xtf, bf, rc, xc (7–11), Vmmax, Vmmin, Imax (13–15); P_g, Q_g, Vtar, basekVac and the losses of slack and droop converters");
        } else {
            c.push_str("Q_g, Vtar, rtf, xtf, bf, rc, xc, basekVac, Vmmax, Vmmin, Imax (5–15), LossA, LossB, LossCrec, LossCinv (17–20); P_g of slack and droop converters");
        }
        if present(&convdc, 21) {
            c.push_str(
                "; DROOP, PDCSET, VDCSET, DVDCSET (21–24) of converters that are not droop converters",
            );
        }
        if present(&convdc, 25) {
            c.push_str("; columns 25 and above (outputs)");
        }
        dropped.push(c);
    }
    if !branchdc.is_empty() {
        let mut c = "branchdc l, c (4–5), rateB, rateC (7–8)".to_string();
        if present(&branchdc, 10) {
            c.push_str(", columns 10 and above (outputs)");
        }
        dropped.push(c);
    }
    warnings.push(format!(
        "not used by the DC power flow and dropped: {}",
        dropped.join("; ")
    ));
    if pdc
        .iter()
        .zip(&buses)
        .any(|(&p, b)| p != 0.0 && matches!(b.kind, BusKind::Slack { .. }))
    {
        warnings.push(
            "the busdc PDC of a DC slack bus is part of the slack's net injection in the results".into(),
        );
    }

    let bases = Bases {
        power_mw: mva_dc,
        voltage_kv: base_kv[0],
        configuration,
    };
    if mva_ac != mva_dc && convdc.iter().any(|r| r.get(2) == 3.0) {
        warnings.push(format!(
            "baseMVAac ({}) differs from baseMVAdc ({}): hvdcflow's per unit is on baseMVAdc, so a droop constant is DROOP · baseMVAdc (the same MW characteristic)",
            num(mva_ac),
            num(mva_dc)
        ));
    }
    // The voltage band: the grid's when every bus gives the same, else each bus's own.
    let common = bands.first().copied().flatten();
    let grid_band = common.filter(|_| bands.iter().all(|b| *b == common));
    if grid_band.is_none() {
        for (bus, band) in buses.iter_mut().zip(&bands) {
            if let Some((lo, hi)) = band {
                bus.v_min_pu = Some(*lo);
                bus.v_max_pu = Some(*hi);
            }
        }
    }
    if bands.iter().any(Option::is_none) {
        warnings.push(
            "busdc VDCMAX and VDCMIN 0 (no band): those buses keep the default voltage band 0.9..1.1 pu"
                .into(),
        );
    }
    if let Some(ids) = names.lines {
        for (line, id) in lines.iter_mut().zip(ids) {
            line.id = id;
        }
    }
    let name = names.case.unwrap_or(parsed.name);
    let invalid = |source| MatacdcError::Invalid {
        file: file.to_string(),
        source,
    };
    let mut grid = Grid::with_dcdcs(name, bases, buses, lines, Vec::new(), Vec::new()).map_err(invalid)?;
    if let Some((lo, hi)) = grid_band {
        grid = grid.with_voltage_limits(lo, hi).map_err(invalid)?;
    }
    Ok(Import { grid, warnings })
}

/// Reads the MATACDC case at `path` (`-`: standard input; at most
/// [`MAX_CASE_BYTES`](crate::io::read::MAX_FILE_BYTES)) and [`import`]s it. A file that is not
/// UTF-8 is read as Windows-1252 (common for MATLAB files written on Windows), with a warning.
pub fn load_matacdc(path: impl AsRef<Path>, options: &ImportOptions) -> Result<Import, MatacdcError> {
    let path = path.as_ref();
    let name = display_name(path);
    let bytes = read_bytes(path).map_err(|e| match e {
        ReadError::Io(source) => MatacdcError::Io {
            path: PathBuf::from(&name),
            source,
        },
        ReadError::TooLarge => MatacdcError::TooLarge {
            path: PathBuf::from(&name),
        },
    })?;
    // MATLAB files written on Windows are commonly Windows-1252 (MatACDC's own cases have an en
    // dash, byte 0x96, in a comment): a file that is not UTF-8 is read as Windows-1252.
    let (text, fallback) = match String::from_utf8(bytes) {
        Ok(text) => (text, None),
        Err(e) => {
            let offset = e.utf8_error().valid_up_to();
            let bytes = e.into_bytes();
            let line = bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1;
            (windows_1252(&bytes), Some((line, offset)))
        }
    };
    let mut imported = import(&text, &name, options)?;
    if let Some((line, offset)) = fallback {
        imported.warnings.insert(
            0,
            format!(
                "the file is not UTF-8 (first invalid byte at line {line}, offset {offset}); read as Windows-1252"
            ),
        );
    }
    Ok(imported)
}

#[cfg(test)]
mod tests {
    use super::whole_number;

    #[test]
    fn whole_numbers_as_written() {
        assert_eq!(whole_number("12"), Some(12));
        assert_eq!(whole_number("+12.000"), Some(12));
        assert_eq!(whole_number("1.2e1"), Some(12));
        assert_eq!(whole_number("1200e-2"), Some(12));
        assert_eq!(whole_number("-0"), Some(0));
        assert_eq!(whole_number(".0"), Some(0));
        assert_eq!(whole_number("9007199254740993"), Some(9_007_199_254_740_993));
        assert_eq!(whole_number("1e400"), Some(u128::MAX));
        assert_eq!(whole_number("1.5"), None);
        assert_eq!(whole_number("4503599627370494.8"), None);
        assert_eq!(whole_number("-3"), None);
        assert_eq!(whole_number("1e-400"), None);
        assert_eq!(whole_number("e"), None);
    }
}
