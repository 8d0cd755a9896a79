//! The Newton solver's stop reasons and its numerical edge cases, at the library level.

use crate::common::*;
use hvdcflow::network::PuPfcControl;
use hvdcflow::{Configuration, Grid, GridBuilder, Network, Problem, SolveError, SolveOptions, Termination};

#[test]
fn singular_jacobian_is_a_stop_reason_with_its_column() {
    // Bypass validation at the per-unit level: SPDC-1 controls the radial line B2-B4, whose flow
    // B2's fixed load sets. The n_H column then has no pivot.
    let grid = dcs3();
    let mut net = Network::from_grid(&grid);
    net.pfcs[0].control = PuPfcControl::Power {
        line: grid.line_index("B2-B4").unwrap(),
        at: grid.bus_index("Bb-B4").unwrap(),
        target_pu: 0.3,
        n_h_initial: 0.0,
    };
    let problem = Problem::new(&net);
    let out = problem.solve(&SolveOptions::default());
    let Termination::SingularJacobian { column } = out.termination else {
        panic!("expected a singular Jacobian, got {:?}", out.termination);
    };
    assert!(column < problem.dim());
    assert_eq!(out.iterations, 0);
    assert_eq!(out.mismatch_history.len(), 1);
    assert!(out.max_mismatch_pu() > 1.0);
}

#[test]
fn iteration_limit_keeps_the_last_state() {
    let grid = dcs3();
    let err = grid
        .solve(&SolveOptions {
            max_iterations: 1,
            ..SolveOptions::default()
        })
        .unwrap_err();
    let SolveError::NotConverged {
        iterations,
        max_mismatch_pu,
    } = err
    else {
        panic!("{err:?}");
    };
    assert_eq!(iterations, 1);
    assert!(max_mismatch_pu > 1e-10 && max_mismatch_pu < 1.0);
    // The low-level outcome keeps the state after that one step.
    let net = Network::from_grid(&grid);
    let out = Problem::new(&net).solve(&SolveOptions {
        max_iterations: 1,
        ..SolveOptions::default()
    });
    assert_eq!(out.termination, Termination::MaxIterations);
    assert_eq!(out.mismatch_history.len(), 2);
    assert!(out.mismatch_history[1] < out.mismatch_history[0]);
    assert!(out.v_pu.iter().any(|&v| v != 1.0));
}

#[test]
fn a_load_beyond_the_transfer_limit_is_beyond_the_loadability() {
    // One 100 km line of 2.28 Ω loop resistance can deliver at most V²/(4r) ≈ 70 175 MW (at
    // V_L = 0.5 pu); ask 1e6 MW. Newton diverges (bus L's voltage driven negative); the scaled
    // set-points solve up to the nose at 7.02 % of them and no further, which the error says.
    let grid = GridBuilder::new("overload", 500.0, 800.0, Configuration::Bipolar)
        .slack("S", 1.0)
        .p_bus("L", -1e6)
        .line_per_km("S-L", "S", "L", 0.0114, 100.0, 1)
        .build()
        .unwrap();
    let nose = 1.0 / (4.0 * (2.0 * 0.0114 * 100.0 / 1280.0)) * 500.0 / 1e6 * 100.0;
    match grid.solve(&SolveOptions::default()) {
        Err(SolveError::BeyondLoadability {
            percent,
            bus,
            v_pu,
            newton,
            ..
        }) => {
            assert!(
                percent <= nose && percent > nose - 0.5,
                "{percent} % vs the nose {nose} %"
            );
            assert_eq!(bus, "L");
            assert!(v_pu > 0.5 && v_pu < 0.65, "{v_pu}");
            assert!(newton.contains("bus \"L\""), "{newton}");
        }
        other => panic!("expected the loadability error, got {other:?}"),
    }
}

#[test]
fn unbounded_iteration_limit_is_harmless() {
    let pf = dcs3()
        .solve(&SolveOptions {
            max_iterations: usize::MAX,
            ..SolveOptions::default()
        })
        .unwrap();
    assert_eq!(pf.iterations, 3);
}

/// DCS3 with a busbar link of 1e-7 pu (0.13 mΩ) between a new bus Bb-B4x, where line B1-B4s now
/// ends, and Bb-B4s. Its conductance of 1e7 pu puts the round-off of the mismatch near 1e-9 pu,
/// above the default tolerance of 1e-10.
fn with_busbar_link(r_pu: f64) -> Grid {
    let hvdcflow::GridParts {
        name,
        bases,
        mut buses,
        mut lines,
        mut pfcs,
        ..
    } = dcs3().into_parts();
    if let Some(c) = pfcs[0].control.as_mut() {
        c.at = "Bb-B4x".into();
    }
    buses.push(hvdcflow::Bus {
        v_min_pu: None,
        v_max_pu: None,
        base_voltage_kv: None,
        in_service: true,
        id: "Bb-B4x".into(),
        kind: hvdcflow::BusKind::P { p_mw: 0.0 },
    });
    let k = lines.iter().position(|l| l.id == "B1-B4s").unwrap();
    lines[k].to = "Bb-B4x".into();
    let mut link = lines[k].clone();
    link.id = "B4x-B4s".into();
    link.from = "Bb-B4x".into();
    link.to = "Bb-B4s".into();
    link.resistance = hvdcflow::Resistance::PerUnit { r_pu };
    link.length_km = None;
    link.kind = None;
    lines.push(link);
    Grid::new(name, bases, buses, lines, pfcs).unwrap()
}

#[test]
fn tiny_resistance_converges_at_the_roundoff_floor() {
    let grid = with(&with_busbar_link(1e-7), "SPDC-1=blocked");
    let pf = grid.solve(&SolveOptions::default()).unwrap();
    assert!(pf.iterations <= 5, "{:?}", pf.mismatch_history_pu);
    // The mismatch is round-off: below 64 ε times the size of the terms (≈ 2e7 · 1.4e-14).
    assert!(pf.max_mismatch_pu < 1e-6);
    // The state is that of the case without the link (r = 1e-7 pu changes voltages by ~1e-7·I).
    let reference = solve_checked(&with(&dcs3(), "SPDC-1=blocked"));
    for b in &reference.buses {
        assert!((pf.bus(&b.id).unwrap().v_pu - b.v_pu).abs() < 1e-6, "{}", b.id);
    }
    assert!((pf.total_injection_pu() - pf.losses_pu).abs() < 1e-8);
}

#[test]
fn weakly_connected_bus_is_not_mistaken_for_singular() {
    // A junction X hangs on a line of r = 1e11 pu: its Jacobian column is tiny next to the others,
    // but well defined (V_X = V of its neighbour, as no current flows).
    let hvdcflow::GridParts {
        name,
        bases,
        mut buses,
        mut lines,
        pfcs,
        ..
    } = dcs3().into_parts();
    buses.push(hvdcflow::Bus {
        v_min_pu: None,
        v_max_pu: None,
        base_voltage_kv: None,
        in_service: true,
        id: "X".into(),
        kind: hvdcflow::BusKind::P { p_mw: 0.0 },
    });
    let mut weak = lines[0].clone();
    weak.id = "C2-X".into();
    weak.from = "Bb-C2".into();
    weak.to = "X".into();
    weak.resistance = hvdcflow::Resistance::PerUnit { r_pu: 1e11 };
    weak.length_km = None;
    weak.circuits = 1;
    lines.push(weak);
    let grid = Grid::new(name, bases, buses, lines, pfcs).unwrap();
    let pf = solve_checked(&grid);
    assert!((pf.bus("X").unwrap().v_pu - pf.bus("Bb-C2").unwrap().v_pu).abs() < 1e-12);
}
