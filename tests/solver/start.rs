//! Issue 12, item 2: a start that works, the same steps with either solver.

use crate::common::cli::run;
use crate::common::temp::case_file;
use hvdcflow::{parse_case, SolveOptions, SolverKind};

/// A droop bus with a deadband as the only voltage reference, feeding `p_mw` at the other bus.
fn deadband_case(p_mw: f64, deadband_pu: f64) -> String {
    format!(
        r#"[grid]
name = "deadband droop as the only reference"
base_power_mw = 500.0
base_voltage_kv = 800.0
configuration = "bipolar"

[[bus]]
id = "D"
type = "droop"
v_set_pu = 1.0
p_set_mw = 0.0
droop_pu = 0.05
deadband_pu = {deadband_pu}

[[bus]]
id = "L"
type = "p"
p_mw = {p_mw}

[[line]]
id = "D-L"
from = "D"
to = "L"
r_ohm_per_km = 0.0114
length_km = 200.0
"#
    )
}

#[test]
fn a_deadband_droop_as_the_only_reference_solves() {
    // The flat start lay inside the band, where the droop injects a fixed P_set: the first
    // Jacobian was singular ("no pivot for unknown voltage of bus L"), although the case solves
    // (with deadband_pu = 0 it did, at 0.94 pu).
    for (p_mw, below) in [(-400.0, true), (300.0, false)] {
        let c = case_file("deadband_only.toml", deadband_case(p_mw, 0.02));
        let out = run(&["solve", c.path(), "--format", "csv"]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let grid = parse_case(&deadband_case(p_mw, 0.02), "d.toml").unwrap();
        let pf = grid.solve(&SolveOptions::default()).unwrap();
        let v = pf.bus("D").unwrap().v_pu;
        // Outside the band, on the side the balance asks for, and the droop law holds there.
        assert!(if below { v < 0.98 } else { v > 1.02 }, "V_D = {v}");
        let edge = if below { 0.98 } else { 1.02 };
        let p = pf.bus("D").unwrap().p_pu;
        assert!(
            (p - (0.0 - (v - edge) / 0.05)).abs() < 1e-9,
            "P_D = {p} at V_D = {v}"
        );
    }
}

#[test]
fn the_dense_and_the_sparse_solver_take_the_same_steps() {
    // The step policy (chord steps or Newton steps) depends on the problem's size, not on the
    // factorization: the same iterations and mismatch history on DCS3 and a generated grid.
    let dcs3 = crate::common::dcs3();
    let big = hvdcflow::generate(&hvdcflow::GenerateOptions::new(300, 3).with_pfcs(4)).unwrap();
    for grid in [dcs3, big] {
        let o = |solver| SolveOptions {
            solver,
            ..SolveOptions::default()
        };
        let d = grid.solve(&o(SolverKind::Dense)).unwrap();
        let s = grid.solve(&o(SolverKind::Sparse)).unwrap();
        assert_eq!(d.iterations, s.iterations, "{}", grid.name());
        for (a, b) in d.mismatch_history_pu.iter().zip(&s.mismatch_history_pu) {
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(1e-3),
                "{}: {a} vs {b}",
                grid.name()
            );
        }
    }
}

#[test]
fn a_failure_says_where_it_stalled_and_what_to_try() {
    let out = run(&["solve", "data/cigre_dcs3.toml", "--max-iterations", "1"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("it stalled at the power balance at bus"), "{err}");
    assert!(err.contains("raise max_iterations"), "{err}");
}
