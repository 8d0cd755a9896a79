//! Regression tests for the solver-side findings of the fuzz campaign (issue 5): honest
//! convergence with tiny resistances, a start that works (island set-points, singular PFC start),
//! linear-time layout for long PFC chains, non-finite results never reported as solutions, and
//! the dense and sparse factorizations agreeing.

use crate::common::cli::run;
use crate::common::temp::case_file;
use crate::common::*;
use hvdcflow::{
    parse_case, Bus, BusKind, Configuration, Grid, GridBuilder, Line, Pfc, PfcMode, Resistance, SolveError,
    SolveOptions, SolverKind, DEFAULT_N_H_MAX,
};

/// Writes `toml` to a temporary case file named after the test and runs `hvdcflow solve` on it.
fn solve_cli(name: &str, toml: &str, extra: &[&str]) -> std::process::Output {
    let case = case_file(name, toml);
    run(&[&["solve", case.path()], extra].concat())
}

const TINY_LINK: &str = r#"[grid]
base_power_mw = 500.0
base_voltage_kv = 800.0
configuration = "bipolar"

[[bus]]
id = "S"
type = "slack"
v_pu = 1.0

[[bus]]
id = "B"
type = "p"
p_pu = -1.0

[[line]]
id = "S-B"
from = "S"
to = "B"
r_pu = 1e-11
"#;

#[test]
fn a_line_too_short_to_resolve_is_exit_3_naming_it() {
    // Before (with 1e-14 pu): exit 0, "converged", the slack supplying 0 while the load takes
    // 1 pu. 1e-11 pu (13 nΩ on DCS3's bases) is valid input that double precision cannot resolve.
    let out = solve_cli("tiny-link", TINY_LINK, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("line \"S-B\""), "{err}");
    assert!(err.contains("r_pu = 1e-11"), "{err}");
    assert!(err.contains("too small to resolve"), "{err}");
    assert!(err.contains("merge its buses"), "{err}");
    assert!(out.stdout.is_empty());
    // The library says the same, as a typed error.
    let grid = parse_case(TINY_LINK, "tiny.toml").unwrap();
    match grid.solve(&SolveOptions::default()) {
        Err(SolveError::IllConditioned { element, r_pu, .. }) => {
            assert_eq!(element, "line \"S-B\"");
            assert_eq!(r_pu, 1e-11);
        }
        other => panic!("expected IllConditioned, got {other:?}"),
    }
    // The fuzz campaign's 1e-14 pu (a conductance above 1e12 pu) is rejected as input.
    let out = solve_cli("tiny-link-14", &TINY_LINK.replace("1e-11", "1e-14"), &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("line \"S-B\"") && err.contains("r_pu = 1e-14"),
        "{err}"
    );
}

#[test]
fn a_tiny_link_that_carries_no_current_is_exact() {
    // The same link to a junction: no current, F = 0 exactly, an honest solution.
    let toml = TINY_LINK.replace("p_pu = -1.0", "p_pu = 0.0");
    let pf = solve_checked(&parse_case(&toml, "t.toml").unwrap());
    assert_eq!(pf.bus("B").unwrap().v_pu, 1.0);
}

#[test]
fn a_pfc_target_behind_a_tiny_link_is_not_silently_missed() {
    // PFC P holds the flow of the 1e-11 pu line S-As: the control equation cannot be resolved.
    let toml = r#"[grid]
base_power_mw = 500.0
base_voltage_kv = 800.0
configuration = "bipolar"

[[bus]]
id = "S"
type = "slack"
v_pu = 1.0

[[bus]]
id = "A"
type = "p"
p_pu = -0.5

[[bus]]
id = "As"
type = "p"

[[line]]
id = "S-A"
from = "S"
to = "A"
r_pu = 0.01

[[line]]
id = "S-As"
from = "S"
to = "As"
r_pu = 1e-11

[[pfc]]
id = "P"
input = "A"
output = "As"
mode = "power"
line = "S-As"
at = "As"
p_target_pu = 0.3
"#;
    let out = solve_cli("tiny-pfc", toml, &["--format", "json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("line \"S-As\""), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["converged"], false);
}

/// Buses M, S (slack), X, Y; lines S–X, S–Y, X–M; PFC P0 M → X holding line S–X, P1 Y → M holding
/// line S–Y at Y. At n = 0 for both the Jacobian is exactly singular (the root voltage and the two
/// ratios move the same way).
fn symmetric_start_grid(v_slack: f64, v_base_kv: f64) -> Grid {
    let r_ohm = 0.01 * 800.0 * 800.0 / 500.0 / 2.0; // r_pu 0.01 on 800 kV, per conductor
    let line = |id: &str, f: &str, t: &str| Line {
        rating_mw: None,
        in_service: true,
        id: id.into(),
        from: f.into(),
        to: t.into(),
        kind: None,
        resistance: Resistance::Ohm { r_ohm },
        length_km: None,
        circuits: 1,
        rated_current_ka: None,
        g_us_per_km: 0.0,
    };
    let pfc = |id: &str, i: &str, o: &str, l: &str, at: &str, p_mw: f64| Pfc {
        n_h_min: None,
        rating_mw: None,
        in_service: true,
        id: id.into(),
        input: i.into(),
        output: o.into(),
        mode: PfcMode::Power { p_target_mw: p_mw },
        n_h: 0.0,
        control: Some(hvdcflow::ControlledLine {
            line: l.into(),
            at: at.into(),
        }),
        n_h_max: DEFAULT_N_H_MAX,
    };
    GridBuilder::new("symmetric start", 500.0, v_base_kv, Configuration::Bipolar)
        .p_bus("M", 0.0)
        .slack("S", v_slack)
        .p_bus("X", 0.0)
        .p_bus("Y", 0.0)
        .line(line("S-X", "S", "X"))
        .line(line("S-Y", "S", "Y"))
        .line(line("X-M", "X", "M"))
        .pfc(pfc("P0", "M", "X", "S-X", "X", 50.0))
        .pfc(pfc("P1", "Y", "M", "S-Y", "Y", 100.0))
        .build()
        .unwrap()
}

#[test]
fn a_singular_symmetric_start_is_moved_and_solves() {
    let grid = symmetric_start_grid(1.0, 800.0);
    let pf = solve_checked(&grid);
    assert!(pf.iterations <= 8, "{:?}", pf.mismatch_history_pu);
    // The restart is visible at library level.
    let net = hvdcflow::Network::from_grid(&grid);
    let out = hvdcflow::Problem::new(&net).solve(&SolveOptions::default());
    assert!(out.converged());
    assert_eq!(out.restarts, 1);
}

#[test]
fn the_start_follows_the_slack_set_point() {
    // The same physical grid on a voltage base of 800/1.5 kV: the slack is at 1.5 pu. Resistances
    // are in Ω and powers in MW, so the physical solution must be the same.
    let a = solve_checked(&symmetric_start_grid(1.0, 800.0));
    let b = solve_checked(&symmetric_start_grid(1.5, 800.0 / 1.5));
    for (x, y) in a.buses.iter().zip(&b.buses) {
        assert!(
            (x.v_kv - y.v_kv).abs() < 1e-9 * x.v_kv,
            "{}: {} vs {}",
            x.id,
            x.v_kv,
            y.v_kv
        );
        assert!(
            (x.p_mw - y.p_mw).abs() < 1e-7,
            "{}: {} vs {}",
            x.id,
            x.p_mw,
            y.p_mw
        );
    }
    for (x, y) in a.pfcs.iter().zip(&b.pfcs) {
        assert!((x.n_h - y.n_h).abs() < 1e-10, "{}", x.id);
    }
}

#[test]
fn dcs3_rescaled_to_a_slack_at_1_5_pu_gives_the_same_physical_state() {
    let hvdcflow::GridParts {
        name,
        bases,
        mut buses,
        lines,
        mut pfcs,
        ..
    } = dcs3().into_parts();
    let base = solve_checked(&dcs3());
    let mut bases2 = bases;
    bases2.voltage_kv /= 1.5;
    for b in &mut buses {
        if let BusKind::Slack { v_pu } = &mut b.kind {
            *v_pu *= 1.5;
        }
    }
    // The target is in MW already; keep the PFC as it is.
    pfcs[0].n_h = 0.0;
    let rescaled = Grid::new(name, bases2, buses, lines, pfcs).unwrap();
    let pf = solve_checked(&rescaled);
    for (x, y) in base.buses.iter().zip(&pf.buses) {
        assert!((x.v_kv - y.v_kv).abs() < 1e-9 * x.v_kv, "{}", x.id);
        assert!((x.p_mw - y.p_mw).abs() < 1e-7, "{}", x.id);
    }
    assert!((base.pfcs[0].n_h - pf.pfcs[0].n_h).abs() < 1e-12);
}

/// A slack, then a chain of `k` blocked PFCs through junctions, then a load.
fn pfc_chain(k: usize) -> Grid {
    let mut b = GridBuilder::new("chain", 500.0, 800.0, Configuration::Bipolar)
        .slack("S", 1.0)
        .p_bus("J0", 0.0)
        .line_pu("S-J0", "S", "J0", 0.01);
    for i in 0..k {
        b = b.p_bus(format!("J{}", i + 1), 0.0).pfc(Pfc {
            n_h_min: None,
            rating_mw: None,
            in_service: true,
            id: format!("P{i}"),
            input: format!("J{i}"),
            output: format!("J{}", i + 1),
            mode: PfcMode::Blocked,
            n_h: 0.0,
            control: None,
            n_h_max: DEFAULT_N_H_MAX,
        });
    }
    b.p_bus("L", -100.0)
        .line_pu("J-L", format!("J{k}"), "L", 0.01)
        .build()
        .unwrap()
}

#[test]
fn a_chain_of_3000_blocked_pfcs_solves_in_linear_time() {
    // Before: 27 s (cubic layout and report). Not timed here; a regression would show as a test
    // taking tens of seconds.
    let pf = solve_checked(&pfc_chain(3000));
    let v0 = pf.bus("J0").unwrap().v_pu;
    assert!((pf.bus("J3000").unwrap().v_pu - v0).abs() < 1e-15);
    // The last PFC carries what line J-L draws from J3000, counted output → input (so negative).
    let into_line = pf.line("J-L").unwrap().p_from_mw;
    assert!(into_line > 100.0);
    for p in &pf.pfcs {
        assert!((p.p_mw + into_line).abs() < 1e-9, "{}: {}", p.id, p.p_mw);
    }
}

#[test]
fn overflowing_results_are_never_a_solution() {
    // Cases from the fuzz campaign that used to exit 0 with inf or NaN in the output. Whatever
    // validation rejects them with, a solve must never return Ok with a non-finite number.
    let base = "[grid]\nbase_power_mw = BP\nbase_voltage_kv = 800.0\nconfiguration = \"bipolar\"\n\n\
        [[bus]]\nid = \"S\"\ntype = \"slack\"\nv_pu = 1.0\n\n[[bus]]\nid = \"B\"\ntype = \"p\"\np_mw = -100.0\n\n\
        [[line]]\nid = \"S-B\"\nfrom = \"S\"\nto = \"B\"\nr_pu = 0.01\nRATED\n";
    let cases = [
        base.replace("BP", "1e308").replace("RATED", ""),
        base.replace("BP", "500.0")
            .replace("RATED", "rated_current_ka = 1e-308"),
    ];
    for toml in &cases {
        if let Ok(grid) = parse_case(toml, "x.toml") {
            if let Ok(pf) = grid.solve(&SolveOptions::default()) {
                assert_eq!(pf.first_non_finite(), None, "{toml}");
                check_invariants(&grid, &pf);
            }
        }
    }
    // Two slacks, one at 1e155 pu: the line flow overflows.
    let two = GridBuilder::new("two slacks", 500.0, 800.0, Configuration::Bipolar)
        .slack("S", 1.0)
        .slack("T", 1e155)
        .line_pu("S-T", "S", "T", 0.01)
        .build();
    if let Ok(grid) = two {
        assert!(grid.solve(&SolveOptions::default()).is_err());
    }
}

/// Every shipped, special and generated grid: the dense and the sparse path give the same voltages
/// to 1e-12 pu, both solved to a mismatch of 1e-12 pu (at the default 1e-10 pu the voltages are
/// determined only to about 1e-12 pu; see tests/solver/sparse.rs).
#[test]
fn dense_and_sparse_paths_agree() {
    let mut grids = vec![
        dcs3(),
        dcs3_shunt(),
        with(&dcs3(), "SPDC-1=blocked"),
        reversed(&dcs3()),
    ];
    grids.extend(special_grids());
    grids.extend(generated_grids());
    grids.extend(overlay_grids());
    grids.push(symmetric_start_grid(1.0, 800.0));
    for g in &grids {
        let at = |solver| SolveOptions {
            solver,
            tolerance_pu: 1e-12,
            ..SolveOptions::default()
        };
        let dense = g.solve(&at(SolverKind::Dense)).unwrap();
        let sparse = g.solve(&at(SolverKind::Sparse)).unwrap();
        check_invariants(g, &sparse);
        for (a, b) in dense.buses.iter().zip(&sparse.buses) {
            assert!(
                (a.v_pu - b.v_pu).abs() < 1e-12,
                "{}: {} {} vs {}",
                g.name(),
                a.id,
                a.v_pu,
                b.v_pu
            );
        }
        for (a, b) in dense.pfcs.iter().zip(&sparse.pfcs) {
            assert!((a.n_h - b.n_h).abs() < 1e-12, "{}: {}", g.name(), a.id);
        }
    }
}

#[test]
fn a_bus_without_lines_in_a_pfc_group() {
    // A junction tied only by a blocked PFC (no line): its diagonal entry is structurally zero.
    let grid = Grid::new(
        "isolated",
        dcs3().bases(),
        vec![
            Bus {
                v_min_pu: None,
                v_max_pu: None,
                base_voltage_kv: None,
                in_service: true,
                id: "S".into(),
                kind: BusKind::Slack { v_pu: 1.0 },
            },
            Bus {
                v_min_pu: None,
                v_max_pu: None,
                base_voltage_kv: None,
                in_service: true,
                id: "A".into(),
                kind: BusKind::P { p_mw: -50.0 },
            },
            Bus {
                v_min_pu: None,
                v_max_pu: None,
                base_voltage_kv: None,
                in_service: true,
                id: "J".into(),
                kind: BusKind::P { p_mw: 0.0 },
            },
        ],
        vec![Line {
            rating_mw: None,
            in_service: true,
            id: "S-A".into(),
            from: "S".into(),
            to: "A".into(),
            kind: None,
            resistance: Resistance::PerUnit { r_pu: 0.01 },
            length_km: None,
            circuits: 1,
            rated_current_ka: None,
            g_us_per_km: 0.0,
        }],
        vec![Pfc {
            n_h_min: None,
            rating_mw: None,
            in_service: true,
            id: "P".into(),
            input: "A".into(),
            output: "J".into(),
            mode: PfcMode::Fixed,
            n_h: 0.01,
            control: None,
            n_h_max: DEFAULT_N_H_MAX,
        }],
    )
    .unwrap();
    for solver in [SolverKind::Dense, SolverKind::Sparse] {
        let pf = grid
            .solve(&SolveOptions {
                solver,
                ..SolveOptions::default()
            })
            .unwrap();
        check_invariants(&grid, &pf);
        assert!((pf.bus("J").unwrap().v_pu - 1.01 * pf.bus("A").unwrap().v_pu).abs() < 1e-15);
    }
}

#[test]
fn a_large_fixed_ratio_is_stepped_in_when_the_flat_start_fails() {
    // Found by a sweep: these fixed ratios diverged from the flat start (a voltage driven
    // negative) while the neighbouring ratios solved and a warm-started sweep found the state.
    // The solve layer now steps the fixed ratios in from zero (0, 1/4, 1/2, 3/4, then the whole)
    // when the first run fails; both paths agree on the state it finds.
    for (buses, seed, pfcs, id, n_h) in [(200, 1, 4, "PFC2", -0.2), (1000, 3, 20, "PFC8", -0.1)] {
        let g = hvdcflow::generate(&hvdcflow::GenerateOptions::new(buses, seed).with_pfcs(pfcs)).unwrap();
        let g = g
            .with_override(&format!("{id}=n_h:{n_h}").parse().unwrap())
            .unwrap();
        let at = |solver| {
            g.solve(&SolveOptions {
                solver,
                tolerance_pu: 1e-12,
                ..SolveOptions::default()
            })
            .unwrap_or_else(|e| panic!("{buses} buses, {solver:?}: {e}"))
        };
        let (dense, sparse) = (at(SolverKind::Dense), at(SolverKind::Sparse));
        check_invariants(&g, &dense);
        assert_eq!(dense.pfc(id).unwrap().n_h, n_h);
        let apart = max_voltage_difference(&dense, &sparse);
        assert!(apart < 1e-9, "{buses} buses: dense and sparse {apart} pu apart");
        // The state is the one a neighbouring ratio's solution leads to (the same branch).
        let near = g
            .with_override(&format!("{id}=n_h:{}", 0.95 * n_h).parse().unwrap())
            .unwrap()
            .solve(&SolveOptions::default())
            .expect("the neighbouring ratio solves from the flat start");
        let moved = max_voltage_difference(&dense, &near);
        assert!(
            moved < 0.05,
            "{buses} buses: {moved} pu from the neighbouring ratio's state"
        );
    }
}
