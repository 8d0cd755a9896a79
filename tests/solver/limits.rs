//! Operating limits (issue 8 items 1–2): a PFC held at its binding limit (n_h_min, n_h_max,
//! rating) with the target reported as not met, or an error with what is reachable under strict
//! limits; the current target mode; bus, line and converter violations; `--fail-on-violation`.

use crate::common::temp::case_file;
use crate::common::*;
use hvdcflow::solution::Quantity;
use hvdcflow::{parse_case, Grid, SolveError, SolveOptions};
use hvdcflow::{ElementKind, Limit};

fn dcs3_with(from: &str, to: &str) -> Grid {
    let text = dcs3_text();
    assert!(text.contains(from), "{from}");
    parse_case(&text.replacen(from, to, 1), "dcs3.toml").unwrap_or_else(|e| panic!("{e}"))
}

const STRICT: SolveOptions = SolveOptions {
    tolerance_pu: 1e-10,
    max_iterations: 20,
    solver: hvdcflow::SolverKind::Auto,
    strict_limits: true,
};

#[test]
fn a_pfc_beyond_its_ratio_limit_is_held_there_and_says_so() {
    // Table III needs n_H = −0.0019749; allow only ±0.001.
    let g = dcs3_with(
        "n_h = 0.0                        # initial guess",
        "n_h = 0.0\nn_h_max = 0.001",
    );
    let pf = solve_checked(&g);
    let p = pf.pfc("SPDC-1").unwrap();
    assert_eq!((p.target_met, p.at_limit), (Some(false), Some(Limit::NhMin)));
    assert!((p.n_h + 0.001).abs() < 1e-15);
    // Held at −0.001 the line carries less than the 0.5 pu asked, more than the blocked 0.3708.
    let carried = p.p_line_pu.unwrap();
    assert!(carried > 0.3708 && carried < 0.5, "{carried}");
    // Strict: an error that says what is reachable.
    match g.solve(&STRICT) {
        Err(SolveError::TargetOutOfReach {
            reachable: Some((n, p_pu)),
            ..
        }) => {
            assert!((n + 0.001).abs() < 1e-15);
            assert!((p_pu - carried).abs() < 1e-9, "{p_pu} vs {carried}");
        }
        other => panic!("{other:?}"),
    }
    // An explicit n_h_min holds the other side.
    let g = dcs3_with(
        "n_h = 0.0                        # initial guess",
        "n_h = 0.0\nn_h_min = -0.0015",
    );
    let p = solve_checked(&g).pfc("SPDC-1").unwrap().clone();
    assert_eq!(p.at_limit, Some(Limit::NhMin));
    assert!((p.n_h + 0.0015).abs() < 1e-15);
}

#[test]
fn a_pfc_beyond_its_rating_is_held_at_the_rating() {
    // Table III's SPDC-1 handles 0.4947 MW; rate it at 0.3 MW.
    let g = dcs3_with(
        "n_h = 0.0                        # initial guess",
        "n_h = 0.0\nrating_mw = 0.3",
    );
    let pf = solve_checked(&g);
    let p = pf.pfc("SPDC-1").unwrap();
    assert_eq!((p.target_met, p.at_limit), (Some(false), Some(Limit::Rating)));
    assert!((p.converter_mw - 0.3).abs() < 1e-6, "{}", p.converter_mw);
    assert!(pf.violations.is_empty(), "{:?}", pf.violations);
    let err = g.solve(&STRICT).unwrap_err().to_string();
    assert!(
        err.contains("pfc \"SPDC-1\"") && err.contains("rating_mw = 0.3"),
        "{err}"
    );
    // Within its rating nothing is held.
    let g = dcs3_with(
        "n_h = 0.0                        # initial guess",
        "n_h = 0.0\nrating_mw = 0.6",
    );
    let p = solve_checked(&g).pfc("SPDC-1").unwrap().clone();
    assert_eq!((p.target_met, p.at_limit), (Some(true), None));
}

/// The generated grid `generate buses --seed seed --pfcs pfcs` with PFC `id` at `p_pu`.
fn generated_with_target(buses: usize, seed: u64, pfcs: usize, id: &str, p_pu: f64) -> Grid {
    let g = hvdcflow::generate(&hvdcflow::GenerateOptions::new(buses, seed).with_pfcs(pfcs)).unwrap();
    g.with_override(&format!("{id}=p_pu:{p_pu}").parse().unwrap())
        .unwrap()
}

/// Asserts that PFC `id` of `pf` is held at `limit`, `n_H = n_h`, its target not met; returns
/// what its line carries, pu.
fn assert_held(pf: &hvdcflow::PowerFlow, id: &str, limit: Limit, n_h: f64) -> f64 {
    let p = pf.pfc(id).unwrap();
    assert_eq!((p.target_met, p.at_limit), (Some(false), Some(limit)), "{id}");
    assert!((p.n_h - n_h).abs() < 1e-15, "{id}: n_h {}", p.n_h);
    p.p_line_pu.unwrap()
}

/// Solves `g` with strict limits and asserts that PFC `id` is reported out of reach at `limit`;
/// returns the reachable `(n_H, controlled quantity)` the error gives.
fn strict_reach(g: &Grid, opts: SolveOptions, id: &str, limit: Limit) -> Option<(f64, f64)> {
    match g.solve(&SolveOptions {
        strict_limits: true,
        ..opts
    }) {
        Err(SolveError::TargetOutOfReach {
            pfc,
            limit: l,
            reachable,
            ..
        }) => {
            assert_eq!((&*pfc, l), (id, limit));
            reachable
        }
        other => panic!("{id}: {other:?}"),
    }
}

#[test]
fn a_target_far_out_of_reach_is_held_on_the_sparse_path_too() {
    // 1000 pu through PFC1 of a generated 200-bus grid (the sparse path): the first factorization
    // anticipates the set-point, and from a target that far no step along its direction reduces
    // the mismatch. Was "Newton-Raphson diverged at iteration 1" in both modes; now the exact
    // Jacobian is tried next, as on the dense path, and the PFC is held at n_h_min.
    let g = generated_with_target(200, 1, 4, "PFC1", 1000.0);
    assert_held(&solve_checked(&g), "PFC1", Limit::NhMin, -0.25);
    let (n, _) = strict_reach(&g, STRICT, "PFC1", Limit::NhMin).unwrap();
    assert!((n + 0.25).abs() < 1e-15, "{n}");
}

#[test]
fn a_target_whose_run_fails_before_its_ratio_leaves_the_range_is_held_too() {
    // 50 pu through PFC3 of the generated 200-bus grid: Newton drives bus B1's voltage negative
    // at iteration 3 while n_h is still inside ±0.25, so the run never ended "out of reach" and
    // both modes reported the divergence. The limit driver now solves the ends of the PFC's
    // range when a run fails at its target row, finds the target beyond them, and holds it.
    let g = generated_with_target(200, 1, 4, "PFC3", 50.0);
    let carried = assert_held(&solve_checked(&g), "PFC3", Limit::NhMin, -0.25);
    assert!(carried > 1.0 && carried < 50.0, "{carried}");
    let (n, p_pu) = strict_reach(&g, STRICT, "PFC3", Limit::NhMin).unwrap();
    assert!((n + 0.25).abs() < 1e-15, "{n}");
    assert!((p_pu - carried).abs() < 1e-9, "{p_pu} vs {carried}");
}

#[test]
fn targets_whose_runs_fail_elsewhere_are_held_too() {
    // The property test below found three more ways a far target's run fails inside the range:
    // stalled at the balance of the PFC's own junction and input (1), the step driving n_h below
    // -1 while the worst row is a distant bus (2), and stalled at a distant bus with the ratio
    // near its limit (3). Each ended "diverged" (exit 3) on both paths; each is held now.
    for (buses, seed, pfcs, id, target, limit, n_h) in [
        (213, 821_328, 1, "PFC1", 408.2387454642412, Limit::NhMin, -0.25),
        (135, 17_952, 1, "PFC1", -227.1925383765857, Limit::NhMax, 0.25),
        (217, 268_722, 2, "PFC2", -39.181688906061225, Limit::NhMax, 0.25),
    ] {
        let g = generated_with_target(buses, seed, pfcs, id, target);
        for solver in [hvdcflow::SolverKind::Dense, hvdcflow::SolverKind::Sparse] {
            let opts = SolveOptions {
                solver,
                ..SolveOptions::default()
            };
            let pf = g
                .solve(&opts)
                .unwrap_or_else(|e| panic!("{buses} buses, {solver:?}: {e}"));
            check_invariants(&g, &pf);
            assert_held(&pf, id, limit, n_h);
            strict_reach(&g, opts, id, limit);
        }
    }
}

#[test]
fn a_target_whose_run_stalls_at_a_power_balance_is_held_too() {
    // -25 pu through PFC15 of the generated 1000-bus grid (n_h_max carries -23.9 pu): the run
    // stalls at the power balance of bus B41 while another PFC's ratio leaves 1 + n > 0, so the
    // stalled row names no converter and the run ended "diverged" (-24 and -30 pu were held).
    // The driver now also suspects the converter whose target row is worst at the flat start.
    let g = generated_with_target(1000, 3, 20, "PFC15", -25.0);
    let carried = assert_held(&solve_checked(&g), "PFC15", Limit::NhMax, 0.25);
    assert!(carried > -25.0 && carried < -20.0, "{carried}");
    strict_reach(&g, STRICT, "PFC15", Limit::NhMax);
}

#[test]
fn two_targets_beyond_reach_at_once_are_both_held() {
    // The generated 200-bus grid (seed 1) with every PFC at -20 pu solves with every target met;
    // with line L196 out, PFC2 and PFC3 are both beyond reach. The ends of PFC2's range were
    // solved with PFC3 still controlling, and those runs diverged at PFC3's target row (not "out
    // of reach"), so no end counted and the case failed: "no state meets its limits", though
    // -19.5 pu (where PFC3 was the first offender) held both. Same with L183 out ("diverged").
    let mut g = generated_with_target(200, 1, 4, "PFC1", -20.0);
    for k in 2..=4 {
        g = g
            .with_override(&format!("PFC{k}=p_pu:-20").parse().unwrap())
            .unwrap();
    }
    for line in ["L196", "L183"] {
        let out = g
            .edit(|parts| {
                let l = parts.lines.iter_mut().find(|l| l.id.as_str() == line).unwrap();
                l.in_service = false;
            })
            .unwrap();
        let pf = solve_checked(&out);
        for id in ["PFC2", "PFC3"] {
            assert_held(&pf, id, Limit::NhMax, 0.25);
        }
        for id in ["PFC1", "PFC4"] {
            assert_eq!(pf.pfc(id).unwrap().target_met, Some(true), "{line} {id}");
        }
    }
}

#[test]
fn a_pfc_in_current_mode_holds_the_line_current() {
    // 0.3 kA per circuit into Bb-B4s (Table III's 0.5 pu is 0.3128 kA).
    let text = dcs3_text();
    let text = text
        .replace("mode = \"power\"", "mode = \"current\"")
        .replace("p_target_pu = 0.5 ", "i_target_ka = 0.3 ");
    let g = parse_case(&text, "current.toml").unwrap();
    let pf = solve_checked(&g);
    let p = pf.pfc("SPDC-1").unwrap();
    assert!((p.i_line_ka.unwrap() - 0.3).abs() < 1e-9);
    assert!((pf.line("B1-B4s").unwrap().i_ka - 0.3).abs() < 1e-9);
    // 0.3128 kA is the 0.5 pu state: the same n_H as Table III.
    let text2 = text.replace("i_target_ka = 0.3 ", "i_target_ka = 0.31278 ");
    let n = solve_checked(&parse_case(&text2, "c.toml").unwrap()).pfcs[0].n_h;
    assert!((n - -0.0019749).abs() < 2e-6, "{n}");
}

#[test]
fn violations_name_the_element_the_quantity_and_the_limit() {
    // Bb-D1 sits at 1.0078 pu; the A1-C2 cable carries 0.9916 kA.
    let g = dcs3_with("id = \"Bb-D1\"", "id = \"Bb-D1\"\nv_max_pu = 1.005");
    let pf = solve_checked(&g);
    assert_eq!(pf.violations.len(), 1, "{:?}", pf.violations);
    let v = &pf.violations[0];
    assert_eq!(
        (v.element, v.id.as_str(), v.quantity, v.limit),
        (ElementKind::Bus, "Bb-D1", Quantity::VPu, 1.005)
    );
    assert!((v.value - pf.bus("Bb-D1").unwrap().v_pu).abs() < 1e-15);
    let g = dcs3_with("rated_current_ka = 2.265", "rated_current_ka = 0.9");
    let pf = solve_checked(&g);
    let v = pf
        .violations
        .iter()
        .find(|v| v.id == "A1-C2")
        .expect("A1-C2 over its rating");
    assert_eq!((v.quantity, v.limit), (Quantity::IKa, 0.9));
    let g = dcs3_with("id = \"A1-C2\"", "id = \"A1-C2\"\nrating_mw = 700.0");
    let pf = solve_checked(&g);
    let v = pf.violations.iter().find(|v| v.id == "A1-C2").unwrap();
    assert_eq!((v.quantity, v.limit), (Quantity::PMw, 700.0));
    assert!((v.value - pf.line("A1-C2").unwrap().p_to_mw.abs()).abs() < 1e-9);
    // Grid-wide limits in [grid].
    let g = dcs3_with(
        "configuration = \"bipolar\"",
        "configuration = \"bipolar\"\nv_min_pu = 0.99\nv_max_pu = 1.001",
    );
    let pf = solve_checked(&g);
    let ids: Vec<&str> = pf.violations.iter().map(|v| v.id.as_str()).collect();
    assert!(
        ids.contains(&"Bb-C2") && ids.contains(&"Bb-D1") && !ids.contains(&"Bb-A1"),
        "{ids:?}"
    );
    // Limits that make no sense are input errors.
    let text = dcs3_text();
    let bad = text.replacen("id = \"Bb-D1\"", "id = \"Bb-D1\"\nv_min_pu = 1.2", 1);
    let err = parse_case(&bad, "bad.toml").unwrap_err().to_string();
    assert!(err.contains("bus \"Bb-D1\"") && err.contains("v_min_pu"), "{err}");
}

#[test]
fn fail_on_violation_has_its_own_exit_status() {
    let text = dcs3_text();
    let case = case_file(
        "violating",
        text.replacen("id = \"Bb-D1\"", "id = \"Bb-D1\"\nv_max_pu = 1.005", 1),
    );
    let run = |extra: &[&str]| cli::run(&[&["solve", case.path()], extra].concat());
    assert_eq!(run(&[]).status.code(), Some(0));
    let out = run(&["--fail-on-violation", "--format", "json"]);
    assert_eq!(out.status.code(), Some(4));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["violations"][0]["id"], "Bb-D1");
    assert_eq!(doc["violations"][0]["quantity"], "v_pu");
    assert!(String::from_utf8_lossy(&out.stderr).contains("violation"));
    // Without a violation the flag changes nothing.
    let clean = cli::run(&[
        "solve",
        &path("data/cigre_dcs3.toml").display().to_string(),
        "--fail-on-violation",
    ]);
    assert_eq!(clean.status.code(), Some(0));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 64, failure_persistence: None, ..Default::default() })]

    /// Any power target, however far out of reach, through any PFC of a generated grid, on either
    /// path: the default solve meets every target or holds its PFC at a limit, within every n_H
    /// range, and the strict one reports a held PFC as out of reach; it fails only where the
    /// grid has no power flow at an end of the PFC's range. (The class of the two tests above,
    /// found by a sweep of fixed targets.)
    #[test]
    fn any_power_target_is_met_or_held_within_the_ratio_range(
        n in 30usize..300,
        seed in 0u64..1_000_000,
        pfcs in 1usize..5,
        which in 0usize..4,
        log_target in 0.0f64..3.0,
        negative in proptest::bool::ANY,
        sparse in proptest::bool::ANY,
    ) {
        let g = hvdcflow::generate(&hvdcflow::GenerateOptions::new(n, seed).with_pfcs(pfcs)).unwrap();
        proptest::prop_assume!(!g.pfcs().is_empty());
        let pfc = g.pfcs()[which % g.pfcs().len()].clone();
        let id = pfc.id.clone();
        let target = if negative { -1.0 } else { 1.0 } * 10f64.powf(log_target);
        let g = g.with_override(&format!("{id}=p_pu:{target}").parse().unwrap()).unwrap();
        let solver = if sparse { hvdcflow::SolverKind::Sparse } else { hvdcflow::SolverKind::Dense };
        let opts = SolveOptions { solver, ..SolveOptions::default() };
        let pf = match g.solve(&opts) {
            Ok(pf) => pf,
            Err(e) => {
                // A failure stands only where the grid has no power flow at an end of the PFC's
                // range (its n_H limits allow a collapse: the target is beyond reach, but no
                // state at the limit exists to hold).
                let (lo, hi) = (pfc.n_h_min.unwrap_or(-pfc.n_h_max), pfc.n_h_max);
                let at = |n: f64| g.with_override(&format!("{id}=n_h:{n}").parse().unwrap()).unwrap().solve(&opts);
                proptest::prop_assert!(at(lo).is_err() || at(hi).is_err(), "{id}={target} pu: {e:?}");
                return Ok(());
            }
        };
        check_invariants(&g, &pf);
        for (p, limits) in pf.pfcs.iter().zip(g.pfcs()) {
            let (lo, hi) = (limits.n_h_min.unwrap_or(-limits.n_h_max), limits.n_h_max);
            proptest::prop_assert!(p.n_h >= lo - 1e-12 && p.n_h <= hi + 1e-12, "{}: n_h {}", p.id, p.n_h);
            proptest::prop_assert_eq!(p.target_met == Some(false), p.at_limit.is_some(), "{}", p.id);
        }
        // Strictly, one of the PFCs held (holding one far target can leave another's out of
        // reach too) is reported, or the same solution stands.
        let held: Vec<&str> = pf.pfcs.iter().filter(|p| p.at_limit.is_some()).map(|p| p.id.as_str()).collect();
        let strict = g.solve(&SolveOptions { strict_limits: true, ..opts });
        match &strict {
            Ok(_) => proptest::prop_assert!(held.is_empty(), "strict solved, held {held:?}"),
            Err(SolveError::TargetOutOfReach { pfc, .. }) => {
                proptest::prop_assert!(held.contains(&&**pfc), "strict names {pfc}, held {held:?}");
            }
            Err(e) => proptest::prop_assert!(false, "{id}={target} pu: strict {e:?}, held {held:?}"),
        }
    }
}

/// The generated 200-bus grid (seed 4) with `pfcs` PFCs and converter bus B51 (+1191.2 MW) out:
/// the contingency screen's failing outage.
fn without_b51(pfcs: usize, scale: f64) -> Grid {
    let g = hvdcflow::generate(&hvdcflow::GenerateOptions::new(200, 4).with_pfcs(pfcs)).unwrap();
    g.edit(|g| {
        for b in g.buses.iter_mut() {
            if b.id == "B51" {
                b.in_service = false;
            }
            match &mut b.kind {
                hvdcflow::BusKind::P { p_mw } => *p_mw *= scale,
                hvdcflow::BusKind::Droop { p_set_mw, .. } => *p_set_mw *= scale,
                hvdcflow::BusKind::Slack { .. } => {}
            }
        }
    })
    .unwrap()
}

#[test]
fn set_points_beyond_the_loadability_say_so_with_the_fraction_and_the_bus() {
    // B51 out, the rest of the grid cannot carry the set-points: an independent continuation
    // (numpy, scaling every injection and droop P_set from zero) finds the nose at 93.64 % of
    // them with bus B68 at 0.44 pu, the Jacobian singular there (σ_min 4.6e-5), and no solution
    // beyond it. The error said "Newton-Raphson diverged ... voltage of bus B1 became -7.2".
    for pfcs in [0, 4] {
        match without_b51(pfcs, 1.0).solve(&SolveOptions::default()) {
            Err(SolveError::BeyondLoadability {
                percent, bus, v_pu, ..
            }) => {
                assert!((93.0..=93.7).contains(&percent), "{pfcs} PFCs: {percent} %");
                assert_eq!(bus, "B68");
                assert!((0.43..0.5).contains(&v_pu), "{v_pu}");
            }
            other => panic!("{pfcs} PFCs: {other:?}"),
        }
    }
    let msg = without_b51(0, 1.0)
        .solve(&SolveOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with("no power flow solution: the set-points are beyond the grid's loadability")
            && msg.contains("solves up to 93.5 % of them")
            && msg.contains("bus \"B68\""),
        "{msg}"
    );
    // Below the nose the same grid solves (the fraction is a real bound, not a solver artefact).
    let pf = solve_checked(&without_b51(4, 0.93));
    let b68 = pf.buses.iter().find(|b| b.id == "B68").unwrap();
    assert!(b68.v_pu < 0.7, "{}", b68.v_pu);
}
