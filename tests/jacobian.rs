//! The analytic Jacobian (eqs. 13–14 and the PFC rows and columns of eqs. 15–24) against central
//! finite differences of the residual, at random states around the flat start.

mod common;
use common::*;
use hvdcflow::pfc::Unknown;
use hvdcflow::synthetic::SplitMix64;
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
    let power_pfcs = grid
        .pfcs()
        .iter()
        .filter(|p| matches!(p.mode, hvdcflow::PfcMode::Power { .. }))
        .count();
    assert_eq!(ratio_columns, power_pfcs, "one column per controlling PFC");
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
