//! # hvdcflow
//!
//! Static power flow of multi-terminal HVDC grids with serial-parallel DC power flow controllers
//! (SPDC-PFC), after "Power Flow Control in Multi-Terminal HVDC Grids using a Serial-Parallel DC
//! Power Flow Controller" (Sections II-B, III, IV). A PFC in power mode puts its transformation
//! ratio `n_H` into the Newton–Raphson Jacobian as an extra unknown, with one row and one column
//! per controller (eqs. 15–24), so the solver finds the `n_H` that holds a line's power at its
//! set-point.
//!
//! # The pipeline
//!
//! Data flows one way; each stage is a folder and only borrows the one before it:
//!
//! ```text
//! io (TOML, MATACDC, profiles; one capped reader)
//!   → model::Grid        validated case, engineering units, ids resolved to typed indices
//!   → network::Network   per unit: the one conversion; conductance matrix G (eqs. 5–6)
//!   → equations          layout of unknowns, device laws written once, residual and Jacobian
//!   → solve              Newton (pure numerics), the limit driver around it, set-points, sensitivities
//!   → solution::Flows    per unit, the one post-processing (powers, currents, islands, violations)
//!   → solution::PowerFlow  engineering units by id          → render: text, CSV, JSON
//!                          ↘ studies (sweep, place, contingency, time series), the binary
//! ```
//!
//! ```
//! use hvdcflow::{parse_case, PfcOverride, SolveOptions};
//!
//! let grid = parse_case(include_str!("../data/cigre_dcs3.toml"), "cigre_dcs3.toml")?;
//! // Table III: SPDC-1 holds 0.5 pu received at Bb-B4s.
//! let pf = grid.solve(&SolveOptions::default())?;
//! let pfc = pf.pfc("SPDC-1").unwrap();
//! assert!((pfc.n_h - (-0.0019749)).abs() < 1e-6);
//! // Table II: the same case with the PFC blocked.
//! let blocked = grid.with_override(&"SPDC-1=blocked".parse::<PfcOverride>()?)?;
//! let pf2 = blocked.solve(&SolveOptions::default())?;
//! assert!((pf2.bus("Bb-B1").unwrap().v_pu - 1.0010572).abs() < 1e-6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The case file, key by key with units, defaults, bounds and the MATACDC mapping, is specified in
//! `docs/case-format.md` (in the repository and the crate package); the README gives the command
//! line, the conventions and the measured figures.
#![deny(missing_docs)]

pub mod dynamics;
pub mod equations;
pub mod error;
pub mod generate;
pub mod graph;
pub mod io;
pub mod linalg;
pub mod lti;
pub mod model;
pub mod network;
pub mod render;
pub mod solution;
pub mod solve;
pub mod studies;
pub mod units;

/// The README's code blocks, compiled and run by `cargo test` so the README stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

pub use error::{CaseError, ElementKind, SolveError, ValidationError};
pub use generate::{generate, GenerateError, GenerateOptions};
pub use io::matacdc::{
    export as export_matacdc, import as import_matacdc, load_matacdc, Export, ExportOptions, Import,
    ImportOptions, MatacdcError, PfcExport,
};
pub use io::toml::{load_case, parse_case, to_toml};
pub use model::{
    Bus, BusIx, BusKind, ControlledLine, Converter, Dcdc, DcdcIx, DcdcMode, ElementIx, Grid, GridBuilder,
    GridParts, Limit, Line, LineIx, LineKind, Pfc, PfcIx, PfcMode, PfcOverride, PfcSetting, Resistance,
    DEFAULT_N_H_MAX,
};
pub use network::Network;
pub use render::{render, render_failure_json, Format};
pub use solution::{
    solve, solve_diagnosed, BusIterate, BusResult, Flows, LineResult, PfcIterate, PfcResult, PowerFlow,
    Prepared, SolveFailure,
};
pub use solve::{
    Divergence, Outcome, Power, Problem, SetPoint, SetPointError, SolveOptions, SolverKind, Termination,
    Workspace,
};
pub use studies::timeseries;
pub use studies::timeseries::{Profile, ProfileError, StepResult, StepState, TimeSeriesOptions};
pub use studies::{
    contingency, place, sweep, ContingencyOptions, ContingencyReport, PlaceOptions, PlaceReport, Sweep,
    SweepQuantity, SweepSpec,
};
pub use units::{Bases, Configuration};

#[cfg(test)]
mod architecture {
    //! The pipeline's stages form no import circle: each top-level module of `src/` uses only
    //! modules of a lower stage (test code, after `#[cfg(test)]`, is left out).

    use std::collections::BTreeMap;
    use std::path::Path;

    /// The stage of each top-level module; a module may use only modules of a lower stage.
    const STAGES: [(&str, usize); 15] = [
        ("error", 0),
        ("units", 0),
        ("graph", 0),
        ("model", 1),
        ("network", 2),
        ("linalg", 2),
        ("lti", 2),
        ("equations", 3),
        ("solve", 4),
        ("io", 5),
        ("solution", 5),
        ("render", 6),
        ("studies", 7),
        ("generate", 7),
        ("dynamics", 8),
    ];

    fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).expect("src is readable").flatten() {
            let p = e.path();
            if p.is_dir() {
                files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }

    #[test]
    fn every_module_uses_only_lower_stages() {
        let stage: BTreeMap<&str, usize> = STAGES.into_iter().collect();
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut paths = Vec::new();
        files(&src, &mut paths);
        let mut wrong = Vec::new();
        let mut seen = 0;
        for p in &paths {
            let rel = p.strip_prefix(&src).unwrap();
            let top = rel.components().next().unwrap().as_os_str().to_string_lossy();
            let top = top.trim_end_matches(".rs").to_string();
            let Some(&own) = stage.get(top.as_str()) else {
                continue; // lib.rs, the binary
            };
            seen += 1;
            let text = std::fs::read_to_string(p).unwrap();
            let code = text.split("#[cfg(test)]").next().unwrap_or("");
            for line in code.lines().map(str::trim).filter(|l| !l.starts_with("//")) {
                for (k, _) in line.match_indices("crate::") {
                    let name: String = line[k + 7..]
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if let Some(&used) = stage.get(name.as_str()) {
                        if name != top && used >= own {
                            wrong.push(format!("{}: uses crate::{name}", rel.display()));
                        }
                    }
                }
            }
        }
        assert!(seen > 40, "only {seen} module files found");
        assert!(
            wrong.is_empty(),
            "imports against the pipeline's order:\n{}",
            wrong.join("\n")
        );
    }
}
