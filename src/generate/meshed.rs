//! Ring-and-chord test grids (the older generator, kept for the tests that were written on it),
//! and two helpers on any grid: PFCs inserted blocked on random lines, and power-mode targets from
//! a blocked solve. Deterministic for a given seed ([`SplitMix64`]).

use crate::error::{SolveError, ValidationError};
use crate::generate::rng::SplitMix64;
use crate::model::{Bus, BusKind, ControlledLine, Grid, GridBuilder, Pfc, PfcMode, DEFAULT_N_H_MAX};
use crate::solution::solve;
use crate::solve::SolveOptions;
use crate::units::Configuration;

/// A meshed ±400 kV bipolar grid of `n_buses` buses (at least 3) on 500 MW / 800 kV bases: a ring
/// with `n_buses / 2` random chords, bus `N0` the slack, every tenth bus a droop bus, the others P
/// buses with injections between −2 and +2 pu scaled so that they sum to −1 pu, lines of 50–400 km
/// with the CIGRE cable and overhead resistances.
pub fn meshed_grid(n_buses: usize, seed: u64) -> Result<Grid, ValidationError> {
    let n = n_buses.max(3);
    let mut rng = SplitMix64::new(seed);
    let mut b = GridBuilder::new(
        format!("meshed {n}-bus grid (seed {seed})"),
        500.0,
        800.0,
        Configuration::Bipolar,
    );
    let p: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
    let mean = p.iter().sum::<f64>() / n as f64;
    for (k, &pk) in p.iter().enumerate() {
        let id = format!("N{k}");
        let p_mw = 500.0 * (pk - mean - 1.0 / n as f64);
        b = if k == 0 {
            b.slack(id, 1.0)
        } else if k % 10 == 0 {
            b.droop_bus(id, 1.0, p_mw, 0.05)
        } else {
            b.p_bus(id, p_mw)
        };
    }
    let mut edges: Vec<(usize, usize)> = (0..n).map(|k| (k, (k + 1) % n)).collect();
    let mut tries = 0;
    while edges.len() < n + n / 2 && tries < 10 * n {
        tries += 1;
        let (a, c) = (rng.below(n), rng.below(n));
        if a != c && !edges.iter().any(|&(x, y)| (x, y) == (a, c) || (x, y) == (c, a)) {
            edges.push((a, c));
        }
    }
    for (a, c) in edges {
        let r = if rng.below(2) == 0 { 0.0095 } else { 0.0114 };
        let len = rng.uniform(50.0, 400.0);
        b = b.line_per_km(format!("L{a}-{c}"), format!("N{a}"), format!("N{c}"), r, len, 1);
    }
    b.build()
}

/// Inserts `count` PFCs into a grid, blocked: for each, a line's `to` end is moved to a new bus
/// `<to>s<k>`, and the PFC ties the old `to` bus (input) to the new one (output).
pub fn insert_pfcs(grid: &Grid, count: usize, seed: u64) -> Result<Grid, ValidationError> {
    let mut rng = SplitMix64::new(seed ^ 0x5bd1_e995);
    let mut parts = grid.parts().clone();
    let lines = &mut parts.lines;
    let buses = &mut parts.buses;
    let pfcs = &mut parts.pfcs;
    let mut used = Vec::new();
    for k in 0..count.min(lines.len()) {
        let mut li = rng.below(lines.len());
        while used.contains(&li) {
            li = (li + 1) % lines.len();
        }
        used.push(li);
        let old_to = lines[li].to.clone();
        let new_bus = format!("{old_to}s{k}");
        buses.push(Bus {
            v_min_pu: None,
            v_max_pu: None,
            base_voltage_kv: None,
            in_service: true,
            id: new_bus.clone(),
            kind: BusKind::P { p_mw: 0.0 },
        });
        lines[li].to = new_bus.clone();
        pfcs.push(Pfc {
            n_h_min: None,
            rating_mw: None,
            in_service: true,
            id: format!("PFC-{k}"),
            input: old_to,
            output: new_bus.clone(),
            mode: PfcMode::Blocked,
            n_h: 0.0,
            control: Some(ControlledLine {
                line: lines[li].id.clone(),
                at: new_bus,
            }),
            n_h_max: DEFAULT_N_H_MAX,
        });
    }
    Grid::from_parts(parts)
}

/// Why [`targets_from_blocked`] failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TargetsError {
    /// The blocked grid did not solve.
    #[error("blocked solve: {0}")]
    Solve(Box<SolveError>),
    /// Power mode on every PFC makes the grid invalid (e.g. a floating section).
    #[error("{0}")]
    Invalid(#[from] ValidationError),
}

/// Puts every PFC that has a controlled line into power mode, with a target of `factor` times the
/// power its line carries with all PFCs blocked (found by a blocked solve).
pub fn targets_from_blocked(grid: &Grid, factor: f64) -> Result<Grid, TargetsError> {
    let blocked = grid.edit(|g| g.pfcs.iter_mut().for_each(|p| p.mode = PfcMode::Blocked))?;
    let pf = solve(&blocked, &SolveOptions::default()).map_err(|e| TargetsError::Solve(Box::new(e)))?;
    let mut parts = blocked.into_parts();
    for p in &mut parts.pfcs {
        if let Some(c) = &p.control {
            let line = pf
                .line(&c.line)
                .expect("controlled line exists in a validated grid");
            let into_at_mw = if c.at == line.to {
                -line.p_to_mw
            } else {
                -line.p_from_mw
            };
            p.mode = PfcMode::Power {
                p_target_mw: factor * into_at_mw,
            };
        }
    }
    Ok(Grid::from_parts(parts)?)
}
