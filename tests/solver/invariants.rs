//! Invariants after every solve: every shipped case under every PFC setting of the paper, every
//! case under tests/cases, the special layouts built in code and generated meshed grids.
//! See `common::check_invariants` for the list.

use crate::common::*;
use hvdcflow::{load_case, SolveOptions};

#[test]
fn shipped_cases_under_all_paper_settings() {
    for g in [dcs3(), dcs3_shunt()] {
        for ov in [
            None,
            Some("SPDC-1=blocked"),
            Some("SPDC-1=p_pu:0.4"),
            Some("SPDC-1=p_pu:0.5"),
            Some("SPDC-1=p_mw:150"),
            Some("SPDC-1=n_h:0.002"),
            Some("SPDC-1=n_h:-0.003"),
        ] {
            let grid = ov.map_or_else(|| g.clone(), |o| with(&g, o));
            solve_checked(&grid);
        }
    }
}

#[test]
fn every_case_file_in_tests_cases() {
    let dir = path("tests/cases");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return; // no extra cases yet
    };
    let mut n = 0;
    for e in entries {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let grid = load_case(&p).unwrap_or_else(|e| panic!("{e}"));
            solve_checked(&grid);
            n += 1;
        }
    }
    assert!(n > 0 || !dir.exists());
}

#[test]
fn special_layouts() {
    for g in special_grids() {
        let pf = solve_checked(&g);
        assert!(pf.iterations <= 6, "{}: {:?}", g.name(), pf.mismatch_history_pu);
    }
}

#[test]
fn generated_meshed_grids() {
    for g in generated_grids() {
        let pf = solve_checked(&g);
        assert!(pf.iterations <= 6, "{}: {:?}", g.name(), pf.mismatch_history_pu);
    }
}

#[test]
fn generated_overlay_grids() {
    // Above 12 unknowns the sparse path takes chord steps, which converge linearly (about 0.05
    // per step on these grids): more iterations than Newton, one or two factorizations.
    for g in overlay_grids() {
        let pf = solve_checked(&g);
        assert!(pf.iterations <= 10, "{}: {:?}", g.name(), pf.mismatch_history_pu);
    }
}

#[test]
fn tolerance_option_is_honoured() {
    let loose = dcs3()
        .solve(&SolveOptions {
            tolerance_pu: 1e-3,
            max_iterations: 20,
            ..SolveOptions::default()
        })
        .unwrap();
    let tight = solve_checked(&dcs3());
    assert!(loose.max_mismatch_pu < 1e-3);
    assert!(loose.iterations < tight.iterations);
}

#[test]
fn floating_section_between_power_mode_pfcs_is_rejected() {
    // In this generated grid, buses N6, N7 and N8s0 are joined to the rest only through PFC-0 and
    // PFC-1. With both in power mode every power into the section is fixed and its voltage level
    // is undetermined (the flat-start Jacobian is exactly singular); validation says so.
    use hvdcflow::generate::{insert_pfcs, meshed_grid, targets_from_blocked, TargetsError};
    use hvdcflow::ValidationError;
    let g = insert_pfcs(&meshed_grid(40, 3).unwrap(), 3, 3).unwrap();
    match targets_from_blocked(&g, 0.9) {
        Err(TargetsError::Invalid(ValidationError::FloatingSection { buses, pfcs, dcdcs })) => {
            assert_eq!(buses, ["N6", "N7", "N8s0"]);
            assert_eq!(pfcs, ["PFC-0", "PFC-1"]);
            assert!(dcdcs.is_empty());
        }
        other => panic!("expected a floating section, got {other:?}"),
    }
    // One of the two PFCs in power mode is fine: the other's ratio fixes the section's level.
    let hvdcflow::GridParts {
        name,
        bases,
        buses,
        lines,
        mut pfcs,
        ..
    } = targets_from_blocked(&g, 0.9)
        .map(|g| g.into_parts())
        .unwrap_or_else(|_| g.clone().into_parts());
    assert!(pfcs.iter().all(|p| p.mode == hvdcflow::PfcMode::Blocked));
    pfcs[0].mode = hvdcflow::PfcMode::Power { p_target_mw: 40.0 };
    let one = hvdcflow::Grid::new(name, bases, buses, lines, pfcs).unwrap();
    solve_checked(&one);
}
