//! The TOML case file's records: serde structs that mirror the file (syntax only, unknown keys
//! rejected) and their conversion into [`GridParts`], validated into a [`Grid`]. The format is
//! specified in `docs/case-format.md`.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::error::{ElementKind, ValidationError};
use crate::model::dynamics::{
    BusDynamics, ConverterControl, DcdcDynamics, Dynamics, LineDynamics, PfcDynamics,
};
use crate::model::ids::IdMap;
use crate::model::validate::fields::check_bases;
use crate::model::{
    Bus, BusKind, ControlledLine, Dcdc, DcdcMode, Grid, GridParts, Line, LineKind, Pfc, PfcMode, Resistance,
    DEFAULT_N_H_MAX,
};
use crate::units::{Bases, Configuration, MAX_P_PU};

/// A keyword field's text as written (`type`, `kind`, `mode`, `configuration`): one of the
/// format's keywords by reference, without a copy (a heap copy of each, one per bus and per line,
/// cost a tenth of reading a large case); any other text (a wrong value, quoted back in the
/// error) as written.
#[derive(Clone, PartialEq, Eq)]
pub struct Keyword(KeywordText);

/// What a [`Keyword`] holds.
#[derive(Clone, PartialEq, Eq)]
enum KeywordText {
    /// One of [`KEYWORDS`].
    Known(&'static str),
    /// Any other text.
    Other(String),
}

/// Every keyword of the case format's keyword fields, of every field (which words a field takes
/// is checked when the records become the grid).
const KEYWORDS: [&str; 12] = [
    "p",
    "slack",
    "droop",
    "cable",
    "overhead",
    "blocked",
    "fixed",
    "power",
    "current",
    "bipolar",
    "symmetric_monopole",
    "asymmetric_monopole",
];

impl Keyword {
    /// The keyword's text.
    pub fn as_str(&self) -> &str {
        match &self.0 {
            KeywordText::Known(k) => k,
            KeywordText::Other(s) => s,
        }
    }

    /// The keyword `s` is, if it is one.
    fn known(s: &str) -> Option<Keyword> {
        KEYWORDS
            .iter()
            .find(|k| **k == s)
            .map(|k| Keyword(KeywordText::Known(k)))
    }
}

impl From<&str> for Keyword {
    fn from(s: &str) -> Keyword {
        Keyword::known(s).unwrap_or_else(|| Keyword(KeywordText::Other(s.to_string())))
    }
}

impl std::fmt::Debug for Keyword {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl<'de> Deserialize<'de> for Keyword {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Keyword, D::Error> {
        struct Text;
        impl serde::de::Visitor<'_> for Text {
            type Value = Keyword;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                // As for a `String` field: the messages of a wrong type stay the same.
                f.write_str("a string")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Keyword, E> {
                Ok(Keyword::from(s))
            }
            fn visit_string<E: serde::de::Error>(self, s: String) -> Result<Keyword, E> {
                Ok(Keyword::known(&s).unwrap_or(Keyword(KeywordText::Other(s))))
            }
        }
        d.deserialize_str(Text)
    }
}

/// The whole file, as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// `[grid]`.
    pub grid: GridRecord,
    /// `[[bus]]`.
    #[serde(default)]
    pub bus: Vec<BusRecord>,
    /// `[[line]]`.
    #[serde(default)]
    pub line: Vec<LineRecord>,
    /// `[[pfc]]`.
    #[serde(default)]
    pub pfc: Vec<PfcRecord>,
    /// `[[dcdc]]`.
    #[serde(default)]
    pub dcdc: Vec<DcdcRecord>,
    /// `[dynamics]`: the averaged model's parameters, per element id.
    #[serde(default)]
    pub dynamics: Option<DynamicsRecord>,
}

/// `[dynamics]` as written: one table per element kind, one sub-table per element id.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsRecord {
    /// `[dynamics.bus."ID"]`.
    #[serde(default)]
    pub bus: BTreeMap<String, BusDynamicsRecord>,
    /// `[dynamics.line."ID"]`.
    #[serde(default)]
    pub line: BTreeMap<String, LineDynamicsRecord>,
    /// `[dynamics.pfc."ID"]`.
    #[serde(default)]
    pub pfc: BTreeMap<String, PfcDynamicsRecord>,
    /// `[dynamics.dcdc."ID"]`.
    #[serde(default)]
    pub dcdc: BTreeMap<String, DcdcDynamicsRecord>,
}

/// `[dynamics.bus."ID"]` as written (fields: [`BusDynamics`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct BusDynamicsRecord {
    pub control: Option<String>,
    pub rating_mva: Option<f64>,
    pub energy_kj_per_mva: Option<f64>,
    pub tau_p_s: Option<f64>,
    pub droop_pu: Option<f64>,
    pub kp_v: Option<f64>,
    pub ki_v: Option<f64>,
}

/// `[dynamics.line."ID"]` as written (fields: [`LineDynamics`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct LineDynamicsRecord {
    pub sections: Option<i64>,
    pub l_mh_per_km: Option<f64>,
    pub c_uf_per_km: Option<f64>,
}

/// `[dynamics.pfc."ID"]` as written (fields: [`PfcDynamics`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PfcDynamicsRecord {
    pub m_droop_pu: Option<f64>,
    pub kp: Option<f64>,
    pub ki: Option<f64>,
    pub t_delay_s: Option<f64>,
    pub tau_filter_s: Option<f64>,
    pub c_in_uf: Option<f64>,
    pub tau_ref_s: Option<f64>,
}

/// `[dynamics.dcdc."ID"]` as written (fields: [`DcdcDynamics`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct DcdcDynamicsRecord {
    pub tau_s: Option<f64>,
}

impl DynamicsRecord {
    /// Into the model's [`Dynamics`]: keywords and counts checked here, values and ids by
    /// [`Grid`]'s validation.
    pub fn into_dynamics(self) -> Result<Dynamics, ValidationError> {
        let mut d = Dynamics::default();
        for (id, b) in self.bus {
            let control = match b.control {
                None => None,
                Some(word) => Some(ConverterControl::from_keyword(&word).ok_or_else(|| {
                    ValidationError::BadKeyword {
                        kind: ElementKind::Bus,
                        id: id.clone(),
                        field: "dynamics.control",
                        value: word.clone(),
                        allowed: "voltage, droop, power, none",
                    }
                })?),
            };
            let bd = BusDynamics {
                control,
                rating_mva: b.rating_mva,
                energy_kj_per_mva: b.energy_kj_per_mva,
                tau_p_s: b.tau_p_s,
                droop_pu: b.droop_pu,
                kp_v: b.kp_v,
                ki_v: b.ki_v,
            };
            d.buses.insert(id, bd);
        }
        for (id, l) in self.line {
            let sections = match l.sections {
                None => None,
                Some(n) if (1..=1000).contains(&n) => Some(n as u32),
                Some(n) => {
                    return Err(ValidationError::BadValue {
                        kind: ElementKind::Line,
                        id,
                        field: "dynamics.sections",
                        value: n as f64,
                        requirement: "must be an integer from 1 to 1000",
                    })
                }
            };
            let ld = LineDynamics {
                sections,
                l_mh_per_km: l.l_mh_per_km,
                c_uf_per_km: l.c_uf_per_km,
            };
            d.lines.insert(id, ld);
        }
        for (id, p) in self.pfc {
            let pd = PfcDynamics {
                m_droop_pu: p.m_droop_pu,
                kp: p.kp,
                ki: p.ki,
                t_delay_s: p.t_delay_s,
                tau_filter_s: p.tau_filter_s,
                c_in_uf: p.c_in_uf,
                tau_ref_s: p.tau_ref_s,
            };
            d.pfcs.insert(id, pd);
        }
        for (id, x) in self.dcdc {
            d.dcdcs.insert(id, DcdcDynamics { tau_s: x.tau_s });
        }
        Ok(d)
    }
}

/// `[grid]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridRecord {
    /// Case name.
    pub name: Option<String>,
    /// `S_base`, MW.
    pub base_power_mw: f64,
    /// `V_base`, kV.
    pub base_voltage_kv: f64,
    /// `bipolar` | `symmetric_monopole` | `asymmetric_monopole`.
    pub configuration: Keyword,
    /// Default lowest bus voltage before a violation, pu (0.9).
    pub v_min_pu: Option<f64>,
    /// Default highest bus voltage before a violation, pu (1.1).
    pub v_max_pu: Option<f64>,
}

/// `[[bus]]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusRecord {
    /// Bus id.
    pub id: String,
    /// `slack` | `p` | `droop`.
    #[serde(rename = "type")]
    pub kind: Keyword,
    /// Slack voltage, pu.
    pub v_pu: Option<f64>,
    /// P-bus injection, MW.
    pub p_mw: Option<f64>,
    /// P-bus injection, pu.
    pub p_pu: Option<f64>,
    /// Droop voltage set-point, pu.
    pub v_set_pu: Option<f64>,
    /// Droop power set-point, MW.
    pub p_set_mw: Option<f64>,
    /// Droop power set-point, pu.
    pub p_set_pu: Option<f64>,
    /// Droop constant k, pu/pu.
    pub droop_pu: Option<f64>,
    /// Droop deadband half-width, pu (default 0).
    pub deadband_pu: Option<f64>,
    /// The bus's own voltage base, kV (default: `[grid]`'s).
    pub base_voltage_kv: Option<f64>,
    /// Lowest voltage before a violation, pu (default: `[grid]`'s).
    pub v_min_pu: Option<f64>,
    /// Highest voltage before a violation, pu (default: `[grid]`'s).
    pub v_max_pu: Option<f64>,
    /// False for an outage (default true).
    pub in_service: Option<bool>,
}

/// `[[line]]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineRecord {
    /// Line id.
    pub id: String,
    /// From bus.
    pub from: String,
    /// To bus.
    pub to: String,
    /// `cable` | `overhead`.
    pub kind: Option<Keyword>,
    /// Length, km.
    pub length_km: Option<f64>,
    /// Ω/km per conductor, per circuit.
    pub r_ohm_per_km: Option<f64>,
    /// Ω per conductor, per circuit.
    pub r_ohm: Option<f64>,
    /// Loop resistance of one circuit, pu.
    pub r_pu: Option<f64>,
    /// Parallel circuits.
    pub circuits: Option<i64>,
    /// Rating per circuit, kA.
    pub rated_current_ka: Option<f64>,
    /// Shunt conductance, µS/km per conductor.
    pub g_us_per_km: Option<f64>,
    /// Rating of the whole line, MW.
    pub rating_mw: Option<f64>,
    /// False for an outage (default true).
    pub in_service: Option<bool>,
}

/// `[[pfc]]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PfcRecord {
    /// PFC id.
    pub id: String,
    /// Shunt terminal bus.
    pub input: String,
    /// Series terminal bus.
    pub output: String,
    /// `blocked` | `fixed` | `power` | `current`.
    pub mode: Keyword,
    /// Ratio (fixed) or initial guess (power, current).
    pub n_h: Option<f64>,
    /// Upper limit of n_H (and −n_h_max the lower one unless n_h_min is given).
    pub n_h_max: Option<f64>,
    /// Controlled line.
    pub line: Option<String>,
    /// Measuring end (default: output).
    pub at: Option<String>,
    /// Target, pu.
    pub p_target_pu: Option<f64>,
    /// Target, MW.
    pub p_target_mw: Option<f64>,
    /// Current target per circuit, kA (mode current).
    pub i_target_ka: Option<f64>,
    /// Lower limit of n_H (default −n_h_max).
    pub n_h_min: Option<f64>,
    /// Converter rating |ΔV·I|, MW.
    pub rating_mw: Option<f64>,
    /// False for an outage (default true).
    pub in_service: Option<bool>,
}

/// `[[dcdc]]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DcdcRecord {
    /// DC/DC converter id.
    pub id: String,
    /// Input bus.
    pub input: String,
    /// Output bus.
    pub output: String,
    /// `fixed` | `power`.
    pub mode: Keyword,
    /// `V_output / V_input` in kV: fixed ratio, or the initial guess (default: ratio of the bases).
    pub ratio: Option<f64>,
    /// Lower ratio limit.
    pub ratio_min: Option<f64>,
    /// Upper ratio limit.
    pub ratio_max: Option<f64>,
    /// Rating, MW.
    pub rating_mw: Option<f64>,
    /// Power through the device input → output, MW (mode power).
    pub p_mw: Option<f64>,
    /// The same in pu.
    pub p_pu: Option<f64>,
    /// False for an outage (default true).
    pub in_service: Option<bool>,
}

/// Exactly one of a MW and a pu form of a power, finite; converts pu to MW with the grid's base.
/// Returns the value in MW and the name of the field it was given in.
fn one_power(
    kind: ElementKind,
    id: &str,
    (mw_field, mw): (&'static str, Option<f64>),
    (pu_field, pu): (&'static str, Option<f64>),
    bases: &Bases,
) -> Result<Option<(f64, &'static str)>, ValidationError> {
    let finite = |field: &'static str, value: f64| {
        if value.is_finite() {
            Ok(())
        } else {
            Err(ValidationError::BadValue {
                kind,
                id: id.to_string(),
                field,
                value,
                requirement: "must be a finite number",
            })
        }
    };
    match (mw, pu) {
        (Some(_), Some(_)) => Err(ValidationError::Conflict {
            kind,
            id: id.to_string(),
            field: pu_field,
            reason: "give the power in MW or in pu, not both",
        }),
        (Some(x), None) => finite(mw_field, x).map(|_| Some((x, mw_field))),
        (None, Some(x)) => {
            finite(pu_field, x)?;
            if x.abs() > MAX_P_PU {
                return Err(ValidationError::BadValue {
                    kind,
                    id: id.to_string(),
                    field: pu_field,
                    value: x,
                    requirement: "is more than 1e6 pu in magnitude",
                });
            }
            let p_mw = bases.p_to_mw(x);
            finite(pu_field, p_mw).map_err(|_| ValidationError::BadValue {
                kind,
                id: id.to_string(),
                field: pu_field,
                value: x,
                requirement: "is too large to convert to MW",
            })?;
            Ok(Some((p_mw, pu_field)))
        }
        (None, None) => Ok(None),
    }
}

fn not_allowed(kind: ElementKind, id: &str, field: &'static str, reason: &'static str) -> ValidationError {
    ValidationError::Conflict {
        kind,
        id: id.to_string(),
        field,
        reason,
    }
}

fn required(kind: ElementKind, id: &str, field: &'static str, hint: &'static str) -> ValidationError {
    ValidationError::MissingField {
        kind,
        id: id.to_string(),
        field,
        hint,
    }
}

impl CaseFile {
    /// Converts the records into a validated grid.
    pub fn into_grid(self) -> Result<Grid, ValidationError> {
        let g = &self.grid;
        let configuration = match g.configuration.as_str() {
            "bipolar" => Configuration::Bipolar,
            "symmetric_monopole" => Configuration::SymmetricMonopole,
            "asymmetric_monopole" => Configuration::AsymmetricMonopole,
            other => {
                return Err(ValidationError::BadKeyword {
                    kind: ElementKind::Grid,
                    id: "grid".into(),
                    field: "configuration",
                    value: other.into(),
                    allowed: "bipolar, symmetric_monopole, asymmetric_monopole",
                })
            }
        };
        let bases = Bases {
            power_mw: g.base_power_mw,
            voltage_kv: g.base_voltage_kv,
            configuration,
        };
        // The grid's own fields first: a bad base must not be reported as a bus's bad pu power.
        check_bases(&bases)?;
        // A DC/DC's default ratio is that of its buses' voltage bases (1 pu/pu), from the first
        // bus of each id (a duplicate id is reported by the validation).
        let nominal_ratios: Vec<f64> = if self.dcdc.is_empty() {
            Vec::new()
        } else {
            let mut base_kv: IdMap<Option<f64>> = IdMap::default();
            for b in &self.bus {
                base_kv.entry(b.id.clone()).or_insert(b.base_voltage_kv);
            }
            let base_of = |id: &str| base_kv.get(id).copied().flatten().unwrap_or(bases.voltage_kv);
            self.dcdc
                .iter()
                .map(|d| base_of(&d.output) / base_of(&d.input))
                .collect()
        };
        // By value: the ids and references move into the grid, they are not copied.
        let buses = self
            .bus
            .into_iter()
            .map(|b| b.into_bus(&bases))
            .collect::<Result<Vec<_>, _>>()?;
        let lines = self
            .line
            .into_iter()
            .map(LineRecord::into_line)
            .collect::<Result<Vec<_>, _>>()?;
        let pfcs = self
            .pfc
            .into_iter()
            .map(|p| p.into_pfc(&bases))
            .collect::<Result<Vec<_>, _>>()?;
        let dcdcs = self
            .dcdc
            .into_iter()
            .zip(nominal_ratios)
            .map(|(d, ratio)| d.into_dcdc(&bases, ratio))
            .collect::<Result<Vec<_>, _>>()?;
        let dynamics = match self.dynamics {
            Some(d) => d.into_dynamics()?,
            None => Dynamics::default(),
        };
        let g = self.grid;
        let (d_lo, d_hi) = crate::model::DEFAULT_V_LIMITS_PU;
        Grid::from_parts(GridParts {
            name: g.name.unwrap_or_default(),
            bases,
            v_min_pu: g.v_min_pu.unwrap_or(d_lo),
            v_max_pu: g.v_max_pu.unwrap_or(d_hi),
            buses,
            lines,
            pfcs,
            dcdcs,
            dynamics,
        })
    }
}

impl BusRecord {
    fn into_bus(self, bases: &Bases) -> Result<Bus, ValidationError> {
        let k = ElementKind::Bus;
        let id = self.id.as_str();
        let p = one_power(k, id, ("p_mw", self.p_mw), ("p_pu", self.p_pu), bases)?;
        let p_set = one_power(
            k,
            id,
            ("p_set_mw", self.p_set_mw),
            ("p_set_pu", self.p_set_pu),
            bases,
        )?;
        let droop_fields = [
            ("v_set_pu", self.v_set_pu.is_some()),
            (p_set.map_or("p_set_mw", |(_, f)| f), p_set.is_some()),
            ("droop_pu", self.droop_pu.is_some()),
            ("deadband_pu", self.deadband_pu.is_some()),
        ];
        let no_droop_fields = |why| {
            droop_fields
                .iter()
                .find(|(_, given)| *given)
                .map_or(Ok(()), |(f, _)| Err(not_allowed(k, id, f, why)))
        };
        let kind = match self.kind.as_str() {
            "slack" => {
                no_droop_fields("only droop buses take droop settings")?;
                if let Some((_, field)) = p {
                    return Err(not_allowed(
                        k,
                        id,
                        field,
                        "a slack bus's power is a result, not an input",
                    ));
                }
                let v_pu = self
                    .v_pu
                    .ok_or_else(|| required(k, id, "v_pu", "a slack bus needs its voltage"))?;
                BusKind::Slack { v_pu }
            }
            "p" => {
                no_droop_fields("only droop buses take droop settings")?;
                if self.v_pu.is_some() {
                    return Err(not_allowed(
                        k,
                        id,
                        "v_pu",
                        "a P bus's voltage is a result; use type = \"slack\"",
                    ));
                }
                BusKind::P {
                    p_mw: p.map_or(0.0, |(x, _)| x),
                }
            }
            "droop" => {
                if let Some((_, field)) = p {
                    return Err(not_allowed(
                        k,
                        id,
                        field,
                        "a droop bus takes p_set_mw or p_set_pu",
                    ));
                }
                if self.v_pu.is_some() {
                    return Err(not_allowed(k, id, "v_pu", "a droop bus takes v_set_pu"));
                }
                BusKind::Droop {
                    deadband_pu: self.deadband_pu.unwrap_or(0.0),
                    v_set_pu: self
                        .v_set_pu
                        .ok_or_else(|| required(k, id, "v_set_pu", "a droop bus needs v_set_pu"))?,
                    p_set_mw: p_set.map(|(x, _)| x).ok_or_else(|| {
                        required(k, id, "p_set_mw", "a droop bus needs p_set_mw or p_set_pu")
                    })?,
                    droop_pu: self
                        .droop_pu
                        .ok_or_else(|| required(k, id, "droop_pu", "a droop bus needs droop_pu (k)"))?,
                }
            }
            other => {
                return Err(ValidationError::BadKeyword {
                    kind: k,
                    id: id.into(),
                    field: "type",
                    value: other.into(),
                    allowed: "slack, p, droop",
                })
            }
        };
        Ok(Bus {
            v_min_pu: self.v_min_pu,
            v_max_pu: self.v_max_pu,
            base_voltage_kv: self.base_voltage_kv,
            in_service: self.in_service.unwrap_or(true),
            id: self.id,
            kind,
        })
    }
}

impl LineRecord {
    fn into_line(self) -> Result<Line, ValidationError> {
        let k = ElementKind::Line;
        let id = self.id.as_str();
        let kind = match self.kind.as_ref().map(Keyword::as_str) {
            None => None,
            Some("cable") => Some(LineKind::Cable),
            Some("overhead") => Some(LineKind::Overhead),
            Some(other) => {
                return Err(ValidationError::BadKeyword {
                    kind: k,
                    id: id.into(),
                    field: "kind",
                    value: other.into(),
                    allowed: "cable, overhead",
                })
            }
        };
        const ONE_OF: &str = "give exactly one of r_pu, r_ohm, or r_ohm_per_km with length_km";
        let resistance = match (self.r_pu, self.r_ohm, self.r_ohm_per_km) {
            (Some(r_pu), None, None) => Resistance::PerUnit { r_pu },
            (None, Some(r_ohm), None) => Resistance::Ohm { r_ohm },
            (None, None, Some(r_ohm_per_km)) => Resistance::PerKm { r_ohm_per_km },
            (None, None, None) => return Err(required(k, id, "r_ohm_per_km", ONE_OF)),
            (Some(_), _, _) => return Err(not_allowed(k, id, "r_pu", ONE_OF)),
            (None, Some(_), Some(_)) => return Err(not_allowed(k, id, "r_ohm", ONE_OF)),
        };
        let circuits = match self.circuits {
            None => 1,
            Some(c) if (1..=i64::from(u32::MAX)).contains(&c) => c as u32,
            Some(c) if c > 0 => {
                return Err(ValidationError::BadValue {
                    kind: k,
                    id: id.into(),
                    field: "circuits",
                    value: c as f64,
                    requirement: "is too large (at most 4294967295)",
                })
            }
            Some(c) => {
                return Err(ValidationError::BadValue {
                    kind: k,
                    id: id.into(),
                    field: "circuits",
                    value: c as f64,
                    requirement: "must be a whole number of at least 1",
                })
            }
        };
        Ok(Line {
            rating_mw: self.rating_mw,
            in_service: self.in_service.unwrap_or(true),
            id: self.id,
            from: self.from,
            to: self.to,
            kind,
            resistance,
            length_km: self.length_km,
            circuits,
            rated_current_ka: self.rated_current_ka,
            g_us_per_km: self.g_us_per_km.unwrap_or(0.0),
        })
    }
}

impl PfcRecord {
    fn into_pfc(self, bases: &Bases) -> Result<Pfc, ValidationError> {
        let k = ElementKind::Pfc;
        let id = self.id.as_str();
        let target = one_power(
            k,
            id,
            ("p_target_mw", self.p_target_mw),
            ("p_target_pu", self.p_target_pu),
            bases,
        )?;
        let control = match (self.line, self.at) {
            (Some(line), at) => Some(ControlledLine {
                line,
                at: at.unwrap_or_else(|| self.output.clone()),
            }),
            (None, Some(_)) => return Err(not_allowed(k, id, "at", "`at` needs `line`")),
            (None, None) => None,
        };
        let mode = match self.mode.as_str() {
            "blocked" => {
                if self.n_h.is_some() {
                    return Err(not_allowed(
                        k,
                        id,
                        "n_h",
                        "a blocked PFC has n_h = 0 (it would be ignored)",
                    ));
                }
                PfcMode::Blocked
            }
            "fixed" => {
                if self.n_h.is_none() {
                    return Err(required(k, id, "n_h", "mode \"fixed\" needs n_h"));
                }
                PfcMode::Fixed
            }
            "power" => PfcMode::Power {
                p_target_mw: target.map(|(x, _)| x).ok_or_else(|| {
                    required(
                        k,
                        id,
                        "p_target_pu",
                        "mode \"power\" needs p_target_pu or p_target_mw",
                    )
                })?,
            },
            "current" => PfcMode::Current {
                i_target_ka: self
                    .i_target_ka
                    .ok_or_else(|| required(k, id, "i_target_ka", "mode \"current\" needs i_target_ka"))?,
            },
            other => {
                return Err(ValidationError::BadKeyword {
                    kind: k,
                    id: id.into(),
                    field: "mode",
                    value: other.into(),
                    allowed: "blocked, fixed, power, current",
                })
            }
        };
        if self.i_target_ka.is_some() && !matches!(mode, PfcMode::Current { .. }) {
            return Err(not_allowed(
                k,
                id,
                "i_target_ka",
                "a current target needs mode = \"current\" (it would be ignored)",
            ));
        }
        // A target with another mode would be silently ignored: a typo must not pass unnoticed.
        if let (Some((_, field)), false) = (target, matches!(mode, PfcMode::Power { .. })) {
            return Err(not_allowed(
                k,
                id,
                field,
                "a power target needs mode = \"power\" (it would be ignored)",
            ));
        }
        Ok(Pfc {
            n_h_min: self.n_h_min,
            rating_mw: self.rating_mw,
            in_service: self.in_service.unwrap_or(true),
            id: self.id,
            input: self.input,
            output: self.output,
            mode,
            n_h: self.n_h.unwrap_or(0.0),
            control,
            n_h_max: self.n_h_max.unwrap_or(DEFAULT_N_H_MAX),
        })
    }
}

impl DcdcRecord {
    fn into_dcdc(self, bases: &Bases, nominal_ratio: f64) -> Result<Dcdc, ValidationError> {
        let k = ElementKind::Dcdc;
        let id = self.id.as_str();
        let p = one_power(k, id, ("p_mw", self.p_mw), ("p_pu", self.p_pu), bases)?;
        let mode = match self.mode.as_str() {
            "fixed" => {
                if let Some((_, field)) = p {
                    return Err(not_allowed(
                        k,
                        id,
                        field,
                        "a power set-point needs mode = \"power\" (it would be ignored)",
                    ));
                }
                DcdcMode::Fixed
            }
            "power" => DcdcMode::Power {
                p_mw: p
                    .map(|(x, _)| x)
                    .ok_or_else(|| required(k, id, "p_mw", "mode \"power\" needs p_mw or p_pu"))?,
            },
            other => {
                return Err(ValidationError::BadKeyword {
                    kind: k,
                    id: id.into(),
                    field: "mode",
                    value: other.into(),
                    allowed: "fixed, power",
                })
            }
        };
        Ok(Dcdc {
            id: self.id,
            input: self.input,
            output: self.output,
            mode,
            ratio: self.ratio.unwrap_or(nominal_ratio),
            ratio_min: self.ratio_min,
            ratio_max: self.ratio_max,
            rating_mw: self.rating_mw,
            in_service: self.in_service.unwrap_or(true),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::CaseError;

    #[test]
    fn a_keyword_is_one_of_the_formats_words_or_its_own_text() {
        for text in ["", "p", "asymmetric_monopole", "é", "P", "slack ", "powerful"] {
            let k = Keyword::from(text);
            assert_eq!(k.as_str(), text);
            assert_eq!(format!("{k:?}"), format!("{text:?}"));
            assert_eq!(
                matches!(k.0, KeywordText::Known(_)),
                KEYWORDS.contains(&text),
                "{text}"
            );
        }
    }

    fn case(bus_type: &str) -> String {
        format!(
            "[grid]\nbase_power_mw = 100.0\nbase_voltage_kv = 400.0\nconfiguration = \"bipolar\"\n\n\
             [[bus]]\nid = \"A\"\ntype = {bus_type}\nv_pu = 1.0\n"
        )
    }

    #[test]
    fn a_wrong_keyword_is_quoted_back_whatever_its_length() {
        let long = "slack_but_written_out_at_some_length_by_hand";
        for word in ["slak", long] {
            match crate::parse_case(&case(&format!("\"{word}\"")), "k.toml") {
                Err(CaseError::Invalid {
                    source: ValidationError::BadKeyword { field, value, .. },
                    ..
                }) => {
                    assert_eq!(field, "type");
                    assert_eq!(value, word);
                }
                other => panic!("{other:?}"),
            }
        }
        // A keyword that is not a string is a syntax error, as for any string field.
        let err = crate::parse_case(&case("5"), "k.toml").unwrap_err().to_string();
        assert!(err.contains("expected a string"), "{err}");
        assert!(crate::parse_case(&case("\"slack\""), "k.toml").is_ok());
    }
}
