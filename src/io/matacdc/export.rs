//! Writing a [`Grid`] as a MATACDC DC case ([`export`]).

use super::import::tidy;
use super::MatacdcError;
use crate::error::{esc, num};
use crate::graph::UnionFind;
use crate::model::{BusIx, BusKind, DcdcMode, Grid, PfcMode, Resistance};
use crate::units::Configuration;

/// What [`export`] does with a PFC, which MATACDC cannot represent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum PfcExport {
    /// Export the PFC as blocked (`n_H = 0`): its output bus and its input bus become one MATACDC
    /// bus, the lines of the output bus attached to the input bus. A DC/DC converter in fixed mode
    /// with ratio 1 between buses of one base is merged the same way.
    Blocked,
    /// Refuse a grid with an in-service PFC or DC/DC converter (an error).
    #[default]
    Refuse,
}

/// Options of [`export`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExportOptions {
    /// PFCs and DC/DC converters.
    pub pfc: PfcExport,
}

/// The result of [`export`].
#[derive(Debug, Clone)]
pub struct Export {
    /// The MATACDC case (a MATLAB function file).
    pub text: String,
    /// What the export changed or dropped.
    pub warnings: Vec<String>,
    /// The MATACDC bus number of every bus in service, in case order (a merged bus has its
    /// group's number).
    pub bus_numbers: Vec<(String, u64)>,
}

/// A MATLAB number that reads back to the same `f64`.
fn m_num(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x };
    format!("{x:?}")
}

/// A positive whole number written canonically (no sign, no leading zero), below 2^53.
fn as_number(id: &str) -> Option<u64> {
    let n: u64 = id.parse().ok()?;
    ((1..=(1u64 << 53)).contains(&n) && n.to_string() == id).then_some(n)
}

/// Writes `grid` as a MATACDC DC case. P buses are written as `busdc` PDC (no converter), slack
/// and droop buses as converters of type 2 and 3 whose AC-side columns are placeholders; every
/// line as one branch with `r = pol · r_pu` (its loop resistance in pu on its bus's base).
/// The function name is the case name with every character that MATLAB does not allow in a name
/// replaced by `_` (and `case_` in front unless it starts with a letter).
pub fn export(grid: &Grid, options: &ExportOptions) -> Result<Export, MatacdcError> {
    let mut warnings = Vec::new();
    let bases = grid.bases();
    let pol = match bases.configuration {
        Configuration::AsymmetricMonopole => 1.0,
        Configuration::Bipolar | Configuration::SymmetricMonopole => 2.0,
    };
    let buses = grid.buses();
    let n = buses.len();
    // Groups of buses merged by blocked PFCs and unit-ratio DC/DCs: the output's root is hung
    // under the input's.
    let mut groups = UnionFind::new(n);
    for (k, p) in grid.pfc_ixs().zip(grid.pfcs()) {
        if !grid.pfc_active(k) {
            warnings.push(format!(
                "pfc \"{}\" is out of the solve and is not written",
                esc(&p.id)
            ));
            continue;
        }
        match options.pfc {
            PfcExport::Refuse => {
                return Err(MatacdcError::Export {
                    message: format!(
                        "pfc \"{}\": MATACDC has no power flow controller; export it as blocked (n_H = 0, its two buses merged into one: the option `--pfc blocked`, `PfcExport::Blocked` in the library), or take it out of service (in_service = false)",
                        esc(&p.id)
                    ),
                })
            }
            PfcExport::Blocked => {
                if p.mode != PfcMode::Blocked {
                    warnings.push(format!(
                        "pfc \"{}\" ({} mode) is written as blocked (n_H = 0): buses \"{}\" and \"{}\" become one MATACDC bus",
                        esc(&p.id),
                        p.mode.keyword(),
                        esc(&p.output),
                        esc(&p.input)
                    ));
                } else {
                    warnings.push(format!(
                        "pfc \"{}\" (blocked): buses \"{}\" and \"{}\" become one MATACDC bus",
                        esc(&p.id),
                        esc(&p.output),
                        esc(&p.input)
                    ));
                }
                let (i, o) = grid.pfc_terminals(k);
                groups.union(o.0, i.0);
            }
        }
    }
    for (k, d) in grid.dcdc_ixs().zip(grid.dcdcs()) {
        if !grid.dcdc_active(k) {
            warnings.push(format!(
                "dcdc \"{}\" is out of the solve and is not written",
                esc(&d.id)
            ));
            continue;
        }
        let (i, o) = grid.dcdc_terminals(k);
        let (kv_in, kv_out) = (grid.bus_base_kv(i), grid.bus_base_kv(o));
        let out_of_service = "take it out of service (in_service = false) to export the DC grids on its two sides without it (each then needs its own slack or droop bus)";
        let refuse = |why: String| {
            Err(MatacdcError::Export {
                message: format!(
                    "dcdc \"{}\" between \"{}\" and \"{}\": {why}",
                    esc(&d.id),
                    esc(&d.input),
                    esc(&d.output)
                ),
            })
        };
        match d.mode {
            DcdcMode::Power { p_mw } => {
                return refuse(format!(
                    "MATACDC has no DC/DC converter, and no element that sets the power between two DC buses (this one carries {} MW in power mode); {out_of_service}, or write its power as two injections yourself (p_mw − {} at \"{}\", + {} at \"{}\") where its ratio limits do not bind",
                    num(p_mw),
                    num(p_mw),
                    esc(&d.input),
                    num(p_mw),
                    esc(&d.output)
                ))
            }
            DcdcMode::Fixed if d.ratio != 1.0 || kv_in != kv_out => {
                return refuse(format!(
                    "MATACDC has no DC/DC converter; a fixed-ratio one is written exactly only as one merged bus, which needs ratio 1 between buses of one voltage base (this one: ratio {} kV/kV, {} kV to {} kV, which would put one bus on two voltage bases); {out_of_service}",
                    num(d.ratio),
                    num(kv_in),
                    num(kv_out)
                ))
            }
            DcdcMode::Fixed if options.pfc == PfcExport::Refuse => {
                return refuse(
                    "MATACDC has no DC/DC converter; with fixed ratio 1 between buses of one base it is written exactly as one merged bus with the option `--pfc blocked` (`PfcExport::Blocked` in the library)".into(),
                )
            }
            DcdcMode::Fixed => {}
        }
        warnings.push(format!(
            "dcdc \"{}\" (fixed ratio 1): buses \"{}\" and \"{}\" become one MATACDC bus",
            esc(&d.id),
            esc(&d.output),
            esc(&d.input)
        ));
        groups.union(o.0, i.0);
    }
    let root = groups.roots();
    // The representative of each group (by its root): its voltage-setting bus, else its first bus.
    let mut group_rep: Vec<Option<usize>> = vec![None; n];
    for k in 0..n {
        if !buses[k].in_service {
            continue;
        }
        let r = root[k];
        let sets = !matches!(buses[k].kind, BusKind::P { .. });
        match group_rep[r] {
            None => {
                group_rep[r] = Some(k);
            }
            Some(cur) => {
                let cur_sets = !matches!(buses[cur].kind, BusKind::P { .. });
                if sets && cur_sets {
                    return Err(MatacdcError::Export {
                        message: format!(
                            "buses \"{}\" and \"{}\" both set a voltage and would become one MATACDC bus",
                            esc(&buses[cur].id),
                            esc(&buses[k].id)
                        ),
                    });
                }
                if sets {
                    group_rep[r] = Some(k);
                }
            }
        }
    }
    let mut out_of_service = Vec::new();
    // The written bus of bus `k`'s group (`None` for a bus out of service).
    let head = |k: usize| group_rep[root[k]];
    // Numbers: the ids when every written bus has a numeric one, else 1..N in case order.
    let written: Vec<usize> = (0..n)
        .filter(|&k| buses[k].in_service && head(k) == Some(k))
        .collect();
    let ids: Option<Vec<u64>> = written.iter().map(|&k| as_number(&buses[k].id)).collect();
    let numeric = ids.is_some();
    let mut number = vec![0u64; n];
    for (pos, &k) in written.iter().enumerate() {
        number[k] = ids.as_ref().map_or(pos as u64 + 1, |ids| ids[pos]);
    }
    let mut bus_numbers = Vec::new();
    for k in 0..n {
        if !buses[k].in_service {
            out_of_service.push(esc(&buses[k].id));
            continue;
        }
        if let Some(h) = head(k) {
            number[k] = number[h];
            bus_numbers.push((buses[k].id.clone(), number[h]));
        }
    }
    if !out_of_service.is_empty() {
        warnings.push(format!(
            "buses out of service are not written, nor their lines: {}",
            out_of_service.join(", ")
        ));
    }
    if !numeric {
        warnings.push("bus ids are not all positive whole numbers: the buses are numbered 1..N in case order (the table at the top of the file maps numbers to ids)".into());
    }
    // Power per written bus: sum of the P buses of its group (PDC = −p).
    let mut p_sum = vec![0.0; n];
    for (k, bus) in buses.iter().enumerate() {
        if let (true, BusKind::P { p_mw }) = (bus.in_service, &bus.kind) {
            if let Some(h) = head(k) {
                p_sum[h] += p_mw;
            }
        }
    }

    let mut s = String::new();
    // A MATLAB identifier: letters, digits and `_`, starting with a letter.
    let mut name: String = grid
        .name()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !name.starts_with(|c: char| c.is_ascii_alphabetic()) {
        name = format!("case_{name}");
    }
    s.push_str(&format!(
        "function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = {name}\n"
    ));
    s.push_str(&format!(
        "% Written by hvdcflow from the case \"{}\": DC grid only. The AC-side columns of convdc\n% (BUSAC_I, P_g, Q_g, Vtar, impedances, basekVac, limits, losses) are placeholders.\n",
        esc(grid.name()).replace('\n', " ")
    ));
    if !numeric {
        s.push_str("% bus number -> hvdcflow bus id\n");
        for &k in &written {
            s.push_str(&format!("%   {} -> {}\n", number[k], esc(&buses[k].id)));
        }
    }
    s.push_str(&format!(
        "baseMVAac = {};\nbaseMVAdc = {};\npol = {};\n\n",
        m_num(bases.power_mw),
        m_num(bases.power_mw),
        pol as u32
    ));
    s.push_str("%% DC buses: busdc_i busac_i grid Pdc Vdc basekVdc Vdcmax Vdcmin Cdc\nbusdc = [\n");
    let mut conv = String::new();
    for &k in &written {
        let base = grid.bus_base_kv(BusIx(k)) / pol;
        let v = match buses[k].kind {
            BusKind::Slack { v_pu } => v_pu,
            BusKind::Droop { v_set_pu, .. } => v_set_pu,
            BusKind::P { .. } => 1.0,
        };
        let pdc = 0.0 - p_sum[k];
        let (v_min, v_max) = grid.bus_voltage_limits(BusIx(k));
        s.push_str(&format!(
            "    {} {} 1 {} {} {} {} {} 0;\n",
            number[k],
            number[k],
            m_num(pdc),
            m_num(v),
            m_num(base),
            m_num(v_max),
            m_num(v_min)
        ));
        let placeholders = "0 0.1 0 0 0.1";
        match buses[k].kind {
            BusKind::Slack { v_pu } => conv.push_str(&format!(
                "    {} 2 1 0 0 1 {placeholders} {} 1.1 0.9 1.1 1 0 0 0 0 0 0 {} 0;\n",
                number[k],
                m_num(base),
                m_num(v_pu)
            )),
            BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            } => conv.push_str(&format!(
                "    {} 3 1 0 0 1 {placeholders} {} 1.1 0.9 1.1 1 0 0 0 0 {} {} {} {};\n",
                number[k],
                m_num(base),
                m_num(tidy(droop_pu / bases.power_mw)),
                m_num(-p_set_mw),
                m_num(v_set_pu),
                m_num(deadband_pu)
            )),
            BusKind::P { .. } => {}
        }
    }
    s.push_str("];\n\n");
    s.push_str("%% converters: bus type_dc type_ac P_g Q_g Vtar rtf xtf bf rc xc basekVac Vmmax Vmmin Imax status LossA LossB LossCrec LossCinv droop Pdcset Vdcset dVdcset\nconvdc = [\n");
    s.push_str(&conv);
    s.push_str("];\n\n");
    s.push_str("%% branches: fbusdc tbusdc r l c rateA rateB rateC status\nbranchdc = [\n");
    let mut shunt = Vec::new();
    let mut self_loops = Vec::new();
    let mut parallel = Vec::new();
    for (lk, l) in grid.line_ixs().zip(grid.lines()) {
        let (f, t) = grid.line_ends(lk);
        let (f, t) = (f.0, t.0);
        if !buses[f].in_service || !buses[t].in_service {
            continue;
        }
        if number[f] == number[t] {
            self_loops.push(esc(&l.id));
            continue;
        }
        let lb = grid.bus_bases(BusIx(f));
        let r_loop = match l.resistance {
            Resistance::PerUnit { r_pu } => r_pu,
            Resistance::Ohm { r_ohm } => lb.loop_r_pu(r_ohm, l.circuits),
            Resistance::PerKm { r_ohm_per_km } => {
                lb.loop_r_pu(r_ohm_per_km * l.length_km.unwrap_or(0.0), l.circuits)
            }
        };
        if l.g_us_per_km != 0.0 {
            shunt.push(esc(&l.id));
        }
        if l.circuits > 1 {
            parallel.push(format!("{} ({})", esc(&l.id), l.circuits));
        }
        let rate = l
            .rated_current_ka
            .map_or(0.0, |i| tidy(i * f64::from(l.circuits) * lb.voltage_kv));
        s.push_str(&format!(
            "    {} {} {} 0 0 {} {} {} {};  % {}\n",
            number[f],
            number[t],
            m_num(pol * r_loop),
            m_num(rate),
            m_num(rate),
            m_num(rate),
            u8::from(l.in_service),
            esc(&l.id).replace('\n', " ")
        ));
    }
    s.push_str("];\n");
    if !parallel.is_empty() {
        warnings.push(format!(
            "MATACDC has no circuits column: lines of several circuits are written as one branch of their combined resistance and rating, so their currents come back as the total of the circuits (loading unchanged): {}",
            parallel.join(", ")
        ));
    }
    if !shunt.is_empty() {
        warnings.push(format!(
            "MATACDC has no shunt conductance: dropped on lines {}",
            shunt.join(", ")
        ));
    }
    if !self_loops.is_empty() {
        warnings.push(format!(
            "lines between buses merged into one are not written (they carry no current with n_H = 0): {}",
            self_loops.join(", ")
        ));
    }
    warnings.push("MATACDC branches have no ids: each line id is written as a comment after its row".into());
    Ok(Export {
        text: s,
        warnings,
        bus_numbers,
    })
}
