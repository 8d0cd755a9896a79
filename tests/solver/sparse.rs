//! The sparse Newton path (issue 6): the same solution as the dense path on generated grids (a
//! property test), linear memory, the prepared problem with new set-points, and a 10,000-bus
//! generated case solved in the suite.

use crate::common::*;
use hvdcflow::network::PuBus;
use hvdcflow::{generate, GenerateOptions, Grid, Network, Problem, SolveOptions, SolverKind, Termination};
use hvdcflow::{BusIx, PfcIx};
use proptest::prelude::*;

fn opts(solver: SolverKind) -> SolveOptions {
    SolveOptions {
        solver,
        ..SolveOptions::default()
    }
}

/// Both paths solved to a mismatch of 1e-12 pu agree to `tol` in every voltage and ratio. (At the
/// default 1e-10 pu the voltages are only determined to about 1e-12 pu — a mismatch of 5.9e-11 pu
/// left the dense Newton 1.2e-12 pu off on an 80-bus grid — so the comparison is made at a
/// mismatch where the solution, not the stopping point, is compared.)
fn assert_same_voltages(g: &Grid, tol: f64) {
    let at = |solver| SolveOptions {
        tolerance_pu: 1e-12,
        ..opts(solver)
    };
    let dense = g.solve(&at(SolverKind::Dense)).unwrap();
    let sparse = g.solve(&at(SolverKind::Sparse)).unwrap();
    check_invariants(g, &sparse);
    for (a, b) in dense.buses.iter().zip(&sparse.buses) {
        assert!(
            (a.v_pu - b.v_pu).abs() <= tol,
            "{}: bus {}: dense {} sparse {}",
            g.name(),
            a.id,
            a.v_pu,
            b.v_pu
        );
    }
    for (a, b) in dense.pfcs.iter().zip(&sparse.pfcs) {
        assert!((a.n_h - b.n_h).abs() <= tol, "{}: pfc {}", g.name(), a.id);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    /// Randomly generated overlay grids of 3–150 buses with 0–3 power-mode PFCs, measured at
    /// their junction (the eliminated LDLᵀ) or at the line's far end (the bordered one): the
    /// dense LU (Newton) and the sparse path (chord steps) agree to 1e-12 pu.
    #[test]
    fn dense_and_sparse_agree_on_generated_grids(
        n in 3usize..150,
        seed in 0u64..1_000_000,
        pfcs in 0usize..4,
        far in any::<bool>(),
    ) {
        let pfcs = pfcs.min(n / 10);
        let g = generate(&GenerateOptions::new(n, seed).with_pfcs(pfcs)).unwrap();
        let g = if far { measured_at_far_end(&g) } else { g };
        assert_same_voltages(&g, 1e-12);
    }
}

#[test]
fn the_factorization_follows_the_ratio_unknowns() {
    let workspace = |g: &Grid, kind| Problem::from_network(Network::from_grid(g)).workspace(kind);
    let g = generate(&GenerateOptions::new(300, 3)).unwrap();
    let ws = workspace(&g, SolverKind::Sparse);
    assert!(ws.is_sparse() && ws.is_symmetric());
    // PFCs in series with their lines, as generated, a few or many: each ratio eliminated
    // locally, the LDLᵀ of the rest.
    for pfcs in [4, 12] {
        let with_pfcs = generate(&GenerateOptions::new(300, 3).with_pfcs(pfcs)).unwrap();
        let ws = workspace(&with_pfcs, SolverKind::Sparse);
        assert!(ws.is_sparse() && !ws.is_symmetric() && ws.is_eliminated() && !ws.is_bordered());
        // Measured at the far end they are not eliminable: a few ratio unknowns take the LDLᵀ of
        // the balance block with a dense Schur border, many the general sparse LU.
        let far = measured_at_far_end(&with_pfcs);
        let ws = workspace(&far, SolverKind::Sparse);
        assert!(ws.is_sparse() && !ws.is_symmetric() && !ws.is_eliminated());
        assert_eq!(ws.is_bordered(), pfcs == 4, "{pfcs} PFCs");
    }
    // Auto picks the dense LU for DCS3's 7 unknowns and a sparse one above the threshold.
    assert!(!workspace(&dcs3(), SolverKind::Auto).is_sparse());
    assert!(workspace(&g, SolverKind::Auto).is_sparse());
}

/// The first factorization anticipates the PFCs' set-points (a junction sends `−P*` into its
/// line, the input bus what closes its group's balance), so a grid with n/50 PFCs takes the
/// chord steps of the same grid without them: one factorization, and at most one step more.
/// Without the anticipation the 200-bus grid took 6 steps against 5 and the 1,000- and
/// 10,000-bus grids two factorizations.
#[test]
fn pfc_grids_take_the_steps_of_plain_ones() {
    for (n, seed) in [(200, 1), (200, 2), (1000, 1), (1000, 3), (3000, 1)] {
        let solve = |pfcs: usize| {
            let g = generate(&GenerateOptions::new(n, seed).with_pfcs(pfcs)).unwrap();
            let problem = Problem::from_network(Network::from_grid(&g));
            let mut ws = problem.workspace(SolverKind::Sparse);
            let out = problem.solve_in(&mut ws, &opts(SolverKind::Sparse));
            assert!(out.converged(), "{n} buses, {pfcs} PFCs: {:?}", out.termination);
            (out.iterations, out.factorizations, ws.is_eliminated())
        };
        let (plain_iterations, plain_factorizations, _) = solve(0);
        let (iterations, factorizations, eliminated) = solve(n / 50);
        assert!(eliminated, "{n} buses");
        assert_eq!(
            (plain_factorizations, factorizations),
            (1, 1),
            "{n} buses, seed {seed}"
        );
        assert!(
            iterations <= plain_iterations + 1,
            "{n} buses, seed {seed}: {iterations} steps against {plain_iterations}"
        );
    }
}

#[test]
fn the_jacobian_pattern_grows_with_the_lines_not_n_squared() {
    for n in [1000, 4000] {
        let g = generate(&GenerateOptions::new(n, 1).with_pfcs(n / 50)).unwrap();
        let problem = Problem::from_network(Network::from_grid(&g));
        let nnz = problem.pattern().nnz();
        let m = problem.dim();
        // G's pattern reduced to the group roots plus the PFC rows and columns: a few entries per
        // unknown (mean degree about 3), never m².
        assert!(nnz < 8 * m, "n = {n}: nnz {nnz} for {m} unknowns");
        assert!(problem.network().g.nnz() < 8 * n);
    }
}

#[test]
fn a_prepared_problem_takes_new_set_points_and_reuses_its_factorization_structure() {
    let grid = generate(&GenerateOptions::new(400, 11).with_pfcs(4)).unwrap();
    let mut problem = Problem::from_network(Network::from_grid(&grid));
    let mut ws = problem.workspace(SolverKind::Sparse);
    let options = opts(SolverKind::Sparse);
    assert!(problem.solve_in(&mut ws, &options).converged());
    // Scale every P bus by 0.8 and move the first PFC's target, in place.
    for b in 0..problem.network().n_bus() {
        if let PuBus::P { p_pu } = problem.network().buses[b] {
            problem.set_bus(BusIx(b), PuBus::P { p_pu: 0.8 * p_pu }).unwrap();
        }
    }
    let e = PfcIx(0);
    let target = match problem.network().pfcs[0].control {
        hvdcflow::network::PuPfcControl::Power { target_pu, .. } => target_pu,
        _ => panic!("generated PFCs are in power mode"),
    };
    problem.set_pfc_target(e, 0.9 * target).unwrap();
    let out = problem.solve_in(&mut ws, &options).clone();
    assert!(out.converged(), "{:?}", out.termination);
    // The same answer as a problem built from scratch for the changed grid.
    let fresh = Problem::from_network(problem.network().clone()).solve(&options);
    for (a, b) in out.v_pu.iter().zip(&fresh.v_pu) {
        assert!((a - b).abs() < 1e-12);
    }
    // A change of bus type or PFC mode needs a new problem.
    let slack = (0..problem.network().n_bus())
        .find(|&b| matches!(problem.network().buses[b], PuBus::Slack { .. }))
        .unwrap();
    assert!(problem.set_bus(BusIx(slack), PuBus::P { p_pu: 0.0 }).is_err());
    assert!(problem.set_pfc_ratio(e, 0.01).is_err());
    // A warm start from the last solution converges at once.
    let x = out.x.clone();
    let warm = problem.solve_from_in(&mut ws, &x, &options).unwrap();
    assert_eq!(warm.iterations, 0);
    assert_eq!(warm.termination, Termination::Converged);
}

/// The anticipating first Jacobian reads the PFCs' targets from the problem: a prepared
/// problem whose targets changed takes the steps of a problem built for the new targets.
#[test]
fn new_pfc_targets_are_anticipated_as_in_a_fresh_problem() {
    for (n, seed) in [(1000, 1), (1000, 3), (400, 11)] {
        let grid = generate(&GenerateOptions::new(n, seed).with_pfcs(n / 50)).unwrap();
        let mut problem = Problem::from_network(Network::from_grid(&grid));
        let mut ws = problem.workspace(SolverKind::Sparse);
        let options = opts(SolverKind::Sparse);
        assert!(problem.solve_in(&mut ws, &options).converged());
        for e in 0..problem.network().pfcs.len() {
            if let hvdcflow::network::PuPfcControl::Power { target_pu, .. } =
                problem.network().pfcs[e].control
            {
                problem.set_pfc_target(PfcIx(e), -target_pu).unwrap();
            }
        }
        let out = problem.solve_in(&mut ws, &options).clone();
        let fresh = Problem::from_network(problem.network().clone()).solve(&options);
        assert!(out.converged() && fresh.converged(), "{n} buses, seed {seed}");
        assert_eq!(
            (out.iterations, out.factorizations),
            (fresh.iterations, fresh.factorizations),
            "{n} buses, seed {seed}"
        );
    }
}

/// A junction listed before its input in the case: the group is still rooted at the input
/// (`V_j = V_x·(1 + n)`; rooted at the junction, `V_x = V_j/(1 + n)` would put the ratio column in
/// the input's rows, not proportional to the control row, and the workspace would fall back to the
/// LU at its first factorization). The ratios stay eliminated through the solve, and the solution
/// is the dense path's.
#[test]
fn a_junction_listed_before_its_input_is_still_eliminated() {
    let grid = generate(&GenerateOptions::new(300, 3).with_pfcs(4)).unwrap();
    let outputs: Vec<String> = grid.pfcs().iter().map(|p| p.output.clone()).collect();
    let reordered = grid
        .edit(|g| {
            let (mut first, rest): (Vec<_>, Vec<_>) =
                g.buses.drain(..).partition(|b| outputs.contains(&b.id));
            first.extend(rest);
            g.buses = first;
        })
        .unwrap();
    let problem = Problem::from_network(Network::from_grid(&reordered));
    let mut ws = problem.workspace(SolverKind::Sparse);
    assert!(ws.is_eliminated());
    assert!(problem.solve_in(&mut ws, &opts(SolverKind::Sparse)).converged());
    assert!(ws.is_eliminated(), "no fallback to the LU");
    assert_same_voltages(&reordered, 1e-10);
}

#[test]
fn a_10000_bus_generated_grid_solves_in_the_suite() {
    let grid = generate(&GenerateOptions::new(10_000, 1).with_pfcs(200)).unwrap();
    let pf = grid.solve(&SolveOptions::default()).unwrap();
    assert!(pf.iterations <= 8, "{:?}", pf.mismatch_history_pu);
    check_invariants(&grid, &pf);
    assert_eq!(pf.buses.len(), 10_200);
}
