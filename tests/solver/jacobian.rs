//! The analytic Jacobian (eqs. 13–14 and the PFC rows and columns of eqs. 15–24) against central
//! finite differences of the residual, at random states around the flat start.

use crate::common::*;
use hvdcflow::equations::Unknown;
use hvdcflow::generate::SplitMix64;
use hvdcflow::{Grid, Network, Problem};

/// Central differences with step h have truncation error h²·|F'''|/6 and rounding error
/// ε·|F|/h. With h = 1e-6, |F| ≲ 1e3 and |F'''| ≲ 1e3 pu (G entries up to ~300 pu), both stay
/// below ~1e-7; the tolerance is 1e-6 relative to the entry's size (at least 1).
const H: f64 = 1e-6;
const TOL: f64 = 1e-6;

fn check(grid: &Grid, states: usize, seed: u64) {
    let net = Network::from_grid(grid);
    let problem = Problem::new(&net);
    let m = problem.dim();
    let mut rng = SplitMix64::new(seed);
    let ratio_columns = problem
        .layout()
        .unknowns
        .iter()
        .filter(|u| matches!(u, Unknown::Ratio(_)))
        .count();
    let power_pfcs = grid.pfcs().iter().filter(|p| p.mode.is_controlling()).count();
    let power_dcdcs = grid
        .dcdcs()
        .iter()
        .filter(|d| matches!(d.mode, hvdcflow::DcdcMode::Power { .. }))
        .count();
    assert_eq!(
        ratio_columns,
        power_pfcs + power_dcdcs,
        "one column per controlling PFC or DC/DC converter"
    );
    for _ in 0..states {
        let x: Vec<f64> = problem
            .layout()
            .unknowns
            .iter()
            .map(|u| match u {
                Unknown::Voltage(_) => rng.uniform(0.95, 1.05),
                Unknown::Ratio(_) => rng.uniform(-0.05, 0.05),
            })
            .collect();
        let j = problem.jacobian(&x).unwrap();
        assert_eq!((j.nrows(), j.ncols()), (m, m));
        for c in 0..m {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += H;
            xm[c] -= H;
            let (fp, fm) = (problem.residual(&xp).unwrap(), problem.residual(&xm).unwrap());
            for r in 0..m {
                let fd = (fp[r] - fm[r]) / (2.0 * H);
                let an = j[(r, c)];
                assert!(
                    (an - fd).abs() <= TOL * an.abs().max(1.0),
                    "{}: J[{r},{c}] ({:?} / {:?}) analytic {an} vs finite difference {fd}",
                    grid.name(),
                    problem.layout().equations[r],
                    problem.layout().unknowns[c]
                );
            }
        }
    }
}

#[test]
fn dcs3_power_mode() {
    check(&dcs3(), 20, 1);
}

#[test]
fn dcs3_blocked_plain_newton() {
    // Without a controlling PFC this is the Jacobian of eqs. 13–14 (B4 and B4s merged).
    check(&with(&dcs3(), "SPDC-1=blocked"), 10, 2);
    check(&with(&dcs3(), "SPDC-1=n_h:-0.01"), 10, 3);
}

#[test]
fn dcs3_shunt_and_reversed_orientation() {
    check(&dcs3_shunt(), 10, 4);
    check(&reversed(&dcs3()), 10, 5);
}

#[test]
fn special_layouts() {
    for (k, g) in special_grids().iter().enumerate() {
        check(g, 10, 10 + k as u64);
    }
}

#[test]
fn generated_grids_with_pfcs() {
    for (k, g) in generated_grids().iter().take(3).enumerate() {
        check(g, 3, 20 + k as u64);
    }
}

#[test]
fn overlay_grids_with_pfcs_droop_and_islands() {
    // The terms both paths assemble, on generated overlay grids with droop buses and PFCs (the
    // special layouts above cover several islands).
    for (k, g) in overlay_grids().iter().take(5).enumerate() {
        check(g, 2, 40 + k as u64);
    }
}

#[test]
fn dcdc_converters_in_power_mode_with_several_voltage_levels() {
    // A DC/DC converter's ratio column and throughput row (the sum over the buses beyond it), on
    // two voltage bases, next to a PFC in power mode and a droop bus with a deadband.
    let text = r#"[grid]
base_power_mw = 500.0
base_voltage_kv = 800.0
configuration = "bipolar"
[[bus]]
id = "A"
type = "slack"
v_pu = 1.0
[[bus]]
id = "A2"
type = "p"
p_mw = -200.0
[[bus]]
id = "A3"
type = "droop"
v_set_pu = 1.0
p_set_mw = 50.0
droop_pu = 0.05
deadband_pu = 0.001
[[bus]]
id = "A3s"
type = "p"
[[bus]]
id = "B"
type = "slack"
v_pu = 1.02
base_voltage_kv = 400.0
[[bus]]
id = "B2"
type = "p"
base_voltage_kv = 400.0
[[bus]]
id = "B3"
type = "p"
p_mw = -50.0
base_voltage_kv = 400.0
[[line]]
id = "A-A2"
from = "A"
to = "A2"
r_pu = 0.004
[[line]]
id = "A2-A3s"
from = "A2"
to = "A3s"
r_pu = 0.005
[[line]]
id = "A-A3"
from = "A"
to = "A3"
r_pu = 0.006
[[line]]
id = "B2-B"
from = "B2"
to = "B"
r_pu = 0.01
[[line]]
id = "B2-B3"
from = "B2"
to = "B3"
r_pu = 0.02
[[pfc]]
id = "P"
input = "A3"
output = "A3s"
mode = "power"
line = "A2-A3s"
p_target_mw = 30.0
[[dcdc]]
id = "D"
input = "A2"
output = "B2"
mode = "power"
p_mw = 300.0
"#;
    let g = hvdcflow::parse_case(text, "dcdc.toml").unwrap();
    check(&g, 10, 77);
    solve_checked(&g);
    // The same converter the other way round: the buses beyond it are then on its input side.
    let reversed = text
        .replace(
            "input = \"A2\"\noutput = \"B2\"",
            "input = \"B2\"\noutput = \"A2\"",
        )
        .replace("p_mw = 300.0", "p_mw = -300.0");
    let g = hvdcflow::parse_case(&reversed, "dcdc-reversed.toml").unwrap();
    check(&g, 10, 78);
    solve_checked(&g);
}

#[test]
fn current_mode_control_row() {
    // A PFC holding a line current: its row is (V_o − V_at)·g − I*, ∂/∂V_at = −g, ∂/∂V_o = g.
    let text = dcs3_text()
        .replace("mode = \"power\"", "mode = \"current\"")
        .replace("p_target_pu = 0.5 ", "i_target_ka = 0.3 ");
    check(&hvdcflow::parse_case(&text, "current.toml").unwrap(), 10, 91);
    check(
        &reversed(&hvdcflow::parse_case(&text, "current.toml").unwrap()),
        10,
        92,
    );
}

#[test]
fn wrong_length_is_an_error_not_a_panic() {
    let grid = dcs3();
    let net = Network::from_grid(&grid);
    let problem = Problem::new(&net);
    let err = problem.residual(&[1.0]).unwrap_err();
    assert_eq!((err.expected, err.got), (problem.dim(), 1));
    assert!(problem.jacobian(&[]).is_err());
}

#[test]
fn the_check_detects_a_wrong_entry() {
    // Guard against a test that cannot fail: a Jacobian with one PFC entry dropped must be caught.
    let grid = dcs3();
    let net = Network::from_grid(&grid);
    let problem = Problem::new(&net);
    let x = problem.initial_guess();
    let mut j = problem.jacobian(&x).unwrap();
    let last = problem.dim() - 1;
    j[(last, last)] = 0.0;
    let (mut xp, mut xm) = (x.clone(), x.clone());
    xp[last] += H;
    xm[last] -= H;
    let fd = (problem.residual(&xp).unwrap()[last] - problem.residual(&xm).unwrap()[last]) / (2.0 * H);
    assert!((j[(last, last)] - fd).abs() > TOL * fd.abs().max(1.0));
}
