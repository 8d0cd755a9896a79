//! The mapping of a parsed MATACDC case onto hvdcflow's model ([`import`], [`load_matacdc`]).

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::parse::{parse, Parsed};
use super::MatacdcError;
use crate::error::{esc, num};
use crate::io::read::{display_name, read_bytes, utf8, ReadError};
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

/// One cell of a matrix, with what is needed to report it.
struct Cell<'a> {
    file: &'a str,
    matrix: &'static str,
    names: &'static [&'static str],
    row: usize,
    cells: &'a [(f64, usize)],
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
    /// A bus number: a positive whole number.
    fn bus_number(&self, col: usize) -> Result<u64, MatacdcError> {
        let x = self.get(col);
        if (1.0..=9.007_199_254_740_992e15).contains(&x) && x.fract() == 0.0 {
            Ok(x as u64)
        } else {
            Err(self.err(col, "must be a positive whole number (a bus number)"))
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
    for row in &busdc {
        let n = row.bus_number(1)?;
        if number_ix.insert(n, buses.len()).is_some() {
            return Err(row.err(1, "is a bus number used by an earlier row"));
        }
        let base = row.positive(6)?;
        let v = row.positive(5)?;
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
                droop_pu: droop * mva_dc,
                deadband_pu: deadband,
            }
        };
        kinds[b] = Some(kind);
    }
    for (b, bus) in buses.iter_mut().enumerate() {
        let load = pdc[b];
        bus.kind = match kinds[b].take() {
            None => BusKind::P { p_mw: 0.0 - load },
            Some(BusKind::P { p_mw }) => BusKind::P { p_mw: p_mw - load },
            Some(BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            }) => BusKind::Droop {
                v_set_pu,
                p_set_mw: p_set_mw - load,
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
            from: f.to_string(),
            to: t.to_string(),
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
        "busdc BUSAC_I (2), GRIDDC (3: the DC grids follow from the branches), VDC (5) of buses that are not DC slacks (initial values), VDCMAX, VDCMIN, CDC (7–9)".to_string(),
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
    let grid =
        Grid::with_dcdcs(parsed.name, bases, buses, lines, Vec::new(), Vec::new()).map_err(|source| {
            MatacdcError::Invalid {
                file: file.to_string(),
                source,
            }
        })?;
    Ok(Import { grid, warnings })
}

/// Reads the MATACDC case at `path` (`-`: standard input; at most
/// [`MAX_CASE_BYTES`](crate::io::read::MAX_FILE_BYTES), UTF-8) and [`import`]s it.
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
    let text = utf8(bytes).map_err(|e| MatacdcError::Encoding {
        file: name.clone(),
        line: e.line,
        offset: e.offset,
    })?;
    import(&text, &name, options)
}
