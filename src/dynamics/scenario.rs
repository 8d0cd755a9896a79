//! A scenario: what happens to the grid and when, the secondary layer's timing, and the
//! integration options. A TOML file (`docs/case-format.md`, "Dynamic scenarios"):
//!
//! ```toml
//! [simulation]
//! t_end_s = 10.0
//! output_step_s = 0.001     # sampling of the CSV (the integrator's steps are its own)
//! method = "esdirk34"       # esdirk34 (default) | tr-bdf2 | bdf
//! rtol = 1e-6
//! atol = 1e-9
//!
//! [secondary]
//! delay_s = 0.05            # communication delay between a power-flow run and its dispatch
//! period_s = 0.0            # periodic runs (0: only the scheduled ones)
//!
//! [[event]]
//! t_s = 5.0
//! kind = "dispatch"         # the secondary layer runs the power flow, dispatches after delay_s
//! set = { "SPDC-1.p_target_pu" = 0.4 }
//! ```
//!
//! Event kinds: `step` (the `set` values take effect at `t_s` in the local controls and in the
//! grid the secondary layer solves), `ramp` (linear from the value at `t_s` to `set` over
//! `duration_s`), `dispatch` (`set`, then a power-flow run and a dispatch after the delay),
//! `trip` (`line = "ID"` out of service), `mode` (`pfc = "ID"`, `mode = "blocked" | "power"`). The
//! `set` keys are the time-series profile's `<element id>.<field>` columns.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::dynamics::DynamicsError;
use crate::io::profile::{resolve_target, Target};
use crate::model::ids::{LineIx, PfcIx};
use crate::model::Grid;

/// The integration method (diffsol's). The default is [`Method::Esdirk34`]: on CIGRE B4 the
/// variable-order BDF kept a 15 Hz oscillation of 7e-4 pu alive for 10 s that the linearisation
/// (damping 0.024) and both SDIRK methods let decay — BDF above order 2 is not A-stable, and the
/// grid's lightly damped node modes sit near the imaginary axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Variable-order BDF (stiff; like MATLAB's ode15s); see the caveat above.
    Bdf,
    /// SDIRK with the TR-BDF2 tableau (like ode23t).
    TrBdf2,
    /// ESDIRK34.
    Esdirk34,
}

impl Method {
    /// The keyword: `bdf`, `tr-bdf2`, `esdirk34`.
    pub fn keyword(self) -> &'static str {
        match self {
            Method::Bdf => "bdf",
            Method::TrBdf2 => "tr-bdf2",
            Method::Esdirk34 => "esdirk34",
        }
    }
}

/// What an event does.
#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// Set-points take effect at once.
    Step(Vec<(Target, f64)>),
    /// Set-points move linearly to their values over `duration_s`.
    Ramp {
        /// Targets and final values.
        set: Vec<(Target, f64)>,
        /// Duration, s.
        duration_s: f64,
    },
    /// Set-points in the secondary layer's grid, then a power flow and a dispatch after the delay.
    Dispatch(Vec<(Target, f64)>),
    /// A line trips.
    Trip(LineIx),
    /// A PFC is blocked (`false`) or put in power-flow control (`true`).
    Mode(PfcIx, bool),
}

/// One event.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// When, s.
    pub t_s: f64,
    /// What.
    pub kind: EventKind,
}

/// A parsed scenario, resolved against one grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// End time, s.
    pub t_end_s: f64,
    /// Output sampling, s.
    pub output_step_s: f64,
    /// Method.
    pub method: Method,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance, pu.
    pub atol: f64,
    /// Communication delay of the secondary layer, s.
    pub delay_s: f64,
    /// Period of the secondary layer's runs, s (0: only scheduled ones).
    pub period_s: f64,
    /// Events, sorted by time (stable: the file's order at equal times).
    pub events: Vec<Event>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    simulation: SimRecord,
    #[serde(default)]
    secondary: Option<SecRecord>,
    #[serde(default)]
    event: Vec<EventRecord>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SimRecord {
    t_end_s: f64,
    output_step_s: Option<f64>,
    method: Option<String>,
    rtol: Option<f64>,
    atol: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SecRecord {
    delay_s: Option<f64>,
    period_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EventRecord {
    t_s: f64,
    kind: String,
    #[serde(default)]
    set: BTreeMap<String, f64>,
    duration_s: Option<f64>,
    line: Option<String>,
    pfc: Option<String>,
    mode: Option<String>,
}

/// Default output sampling, s.
pub const DEFAULT_OUTPUT_STEP_S: f64 = 0.001;
/// Default relative tolerance.
pub const DEFAULT_RTOL: f64 = 1e-6;
/// Default absolute tolerance, pu.
pub const DEFAULT_ATOL: f64 = 1e-9;
/// Default communication delay, s (the paper gives none; 0–100 ms is typical).
pub const DEFAULT_DELAY_S: f64 = 0.05;

impl Scenario {
    /// Reads a scenario file (`-`: standard input is not supported; a path).
    pub fn load(path: impl AsRef<Path>, grid: &Grid) -> Result<Scenario, DynamicsError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DynamicsError::Scenario {
            file: name.clone(),
            line: None,
            message: format!("cannot read the file: {e}"),
        })?;
        Scenario::parse(&text, &name, grid)
    }

    /// Parses a scenario's text; `file` names it in messages.
    ///
    /// ```
    /// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
    /// let s = hvdcflow::dynamics::Scenario::parse(
    ///     "[simulation]\nt_end_s = 2.0\n[[event]]\nt_s = 1.0\nkind = \"dispatch\"\nset = { \"SPDC-1.p_target_pu\" = 0.4 }\n",
    ///     "step.toml",
    ///     &grid,
    /// )?;
    /// assert_eq!(s.events.len(), 1);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn parse(text: &str, file: &str, grid: &Grid) -> Result<Scenario, DynamicsError> {
        let err = |line: Option<usize>, message: String| DynamicsError::Scenario {
            file: file.to_string(),
            line,
            message,
        };
        let raw: File = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| crate::io::toml::read::line_of(text, s.start));
            err(line, e.message().trim().to_string())
        })?;
        let sim = raw.simulation;
        let positive = |field: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(err(
                    None,
                    format!("{field} = {x}: must be a positive finite number"),
                ))
            }
        };
        let t_end_s = positive("simulation.t_end_s", sim.t_end_s)?;
        let output_step_s = positive(
            "simulation.output_step_s",
            sim.output_step_s.unwrap_or(DEFAULT_OUTPUT_STEP_S),
        )?;
        if t_end_s / output_step_s > 1e7 {
            return Err(err(
                None,
                "simulation: more than 10 million output samples; raise output_step_s".into(),
            ));
        }
        let method = match sim.method.as_deref().unwrap_or("esdirk34") {
            "bdf" => Method::Bdf,
            "tr-bdf2" => Method::TrBdf2,
            "esdirk34" => Method::Esdirk34,
            m => {
                return Err(err(
                    None,
                    format!("simulation.method = \"{m}\": expected one of bdf, tr-bdf2, esdirk34"),
                ))
            }
        };
        let rtol = positive("simulation.rtol", sim.rtol.unwrap_or(DEFAULT_RTOL))?;
        let atol = positive("simulation.atol", sim.atol.unwrap_or(DEFAULT_ATOL))?;
        let (delay_s, period_s) = match raw.secondary {
            Some(s) => (s.delay_s.unwrap_or(DEFAULT_DELAY_S), s.period_s.unwrap_or(0.0)),
            None => (DEFAULT_DELAY_S, 0.0),
        };
        for (field, x) in [("secondary.delay_s", delay_s), ("secondary.period_s", period_s)] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(err(
                    None,
                    format!("{field} = {x}: must be a finite number, zero or more"),
                ));
            }
        }
        if period_s > 0.0 && t_end_s / period_s > 1e6 {
            return Err(err(
                None,
                "secondary.period_s: more than a million runs; raise it".into(),
            ));
        }
        let mut events = Vec::with_capacity(raw.event.len());
        for (k, e) in raw.event.into_iter().enumerate() {
            let at = format!("event #{} (t_s = {})", k + 1, e.t_s);
            if !(e.t_s.is_finite() && e.t_s >= 0.0) {
                return Err(err(
                    None,
                    format!("{at}: t_s must be a finite number, zero or more"),
                ));
            }
            let set = |set: &BTreeMap<String, f64>| -> Result<Vec<(Target, f64)>, DynamicsError> {
                set.iter()
                    .map(|(key, &value)| {
                        let (id, field) = key.rsplit_once('.').ok_or_else(|| {
                            err(
                                None,
                                format!("{at}: set key \"{key}\" is not <element id>.<field>"),
                            )
                        })?;
                        let (target, _) = resolve_target(grid, id, field)
                            .map_err(|m| err(None, format!("{at}: set key \"{key}\": {m}")))?;
                        if matches!(target, Target::InService(_)) {
                            return Err(err(
                                None,
                                format!("{at}: set key \"{key}\": use kind = \"trip\" for an outage"),
                            ));
                        }
                        if !value.is_finite() {
                            return Err(err(
                                None,
                                format!("{at}: set key \"{key}\" = {value}: must be finite"),
                            ));
                        }
                        Ok((target, value))
                    })
                    .collect()
            };
            let kind = match e.kind.as_str() {
                "step" => EventKind::Step(set(&e.set)?),
                "dispatch" => EventKind::Dispatch(set(&e.set)?),
                "ramp" => {
                    let d = e
                        .duration_s
                        .ok_or_else(|| err(None, format!("{at}: a ramp needs duration_s")))?;
                    let duration_s = positive("duration_s", d)?;
                    EventKind::Ramp {
                        set: set(&e.set)?,
                        duration_s,
                    }
                }
                "trip" => {
                    let id = e
                        .line
                        .as_deref()
                        .ok_or_else(|| err(None, format!("{at}: a trip needs line = \"ID\"")))?;
                    let l = grid
                        .line_index(id)
                        .ok_or_else(|| err(None, format!("{at}: unknown line \"{id}\"")))?;
                    EventKind::Trip(l)
                }
                "mode" => {
                    let id = e
                        .pfc
                        .as_deref()
                        .ok_or_else(|| err(None, format!("{at}: a mode event needs pfc = \"ID\"")))?;
                    let p = grid
                        .pfc_index(id)
                        .ok_or_else(|| err(None, format!("{at}: unknown pfc \"{id}\"")))?;
                    let on = match e.mode.as_deref() {
                        Some("blocked") => false,
                        Some("power") => true,
                        other => {
                            return Err(err(
                                None,
                                format!("{at}: mode = {other:?}: expected \"blocked\" or \"power\""),
                            ))
                        }
                    };
                    EventKind::Mode(p, on)
                }
                other => {
                    return Err(err(
                        None,
                        format!("{at}: kind = \"{other}\": expected one of step, ramp, dispatch, trip, mode"),
                    ))
                }
            };
            events.push(Event { t_s: e.t_s, kind });
        }
        events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        Ok(Scenario {
            t_end_s,
            output_step_s,
            method,
            rtol,
            atol,
            delay_s,
            period_s,
            events,
        })
    }
}
