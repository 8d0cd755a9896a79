//! The N-1 screen's fallbacks and its parallel, warm-started run: CIGRE B4's DC/DC converters keep
//! their base-case ratio when an outage leaves them a section's only voltage tie (through the
//! binary and against direct solves), the messages name DC/DC converters as DC/DC converters, and
//! the parallel warm-started screen is the sequential flat-start one.

use hvdcflow::studies::{
    contingency, contingency_run, contingency_with_progress, outages, ContingencyOptions, ContingencyReport,
    DcdcFallback, Outage, RunOutcome, ScreenWork,
};
use hvdcflow::{generate, load_case, DcdcMode, GenerateOptions, Grid, SolveOptions};
use serde_json::Value;

use crate::common::cli::run_lossy;
use crate::common::temp::Temp;
use crate::common::{b4_with_pfc, dcs3, measured_at_far_end};

fn b4() -> Grid {
    load_case("data/cigre_b4.toml").unwrap()
}

fn json(args: &[&str]) -> Value {
    let (code, out, err) = run_lossy(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    serde_json::from_str(&out).unwrap()
}

/// Cd-E1's ratio in the base case, as `hvdcflow solve` prints it.
fn base_ratio(dcdc: &str) -> f64 {
    let pf = json(&["solve", "data/cigre_b4.toml", "--format", "json"]);
    let d = pf["dcdcs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["id"] == dcdc)
        .unwrap();
    d["ratio"].as_f64().unwrap()
}

#[test]
fn cli_contingency_b4_answers_every_outage() {
    let r = json(&["contingency", "data/cigre_b4.toml", "--format", "json"]);
    let cases = r["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 13);
    let mut converged = 0;
    for c in cases {
        for which in ["blocked", "controlling"] {
            let run = &c[which];
            let outcome = run["outcome"].as_str().unwrap();
            let error = run["error"].as_str().unwrap_or("");
            match outcome {
                "converged" => converged += 1,
                // A named physical reason: the buses left without a voltage reference.
                "islanded without slack" => assert!(error.starts_with("island of buses ["), "{c}"),
                _ => panic!("{} {which}: {outcome}: {error}", c["outage"]),
            }
            // DC/DC converters are never called PFCs.
            for text in run["fallbacks"]
                .as_array()
                .unwrap()
                .iter()
                .map(|f| f.as_str().unwrap())
                .chain([error])
            {
                assert!(!text.contains("PFCs in power mode (Cd-"), "{text}");
            }
        }
    }
    // 11 of 13 line outages converge (both runs); A1-C1 and B2-B4 island Bm-C1 and Bb-B2.
    assert_eq!(converged, 22);
    // B2-B3 out: DCS2's rest hangs on Cd-E1 only, which keeps its base-case ratio.
    let c = cases.iter().find(|c| c["outage"]["id"] == "B2-B3").unwrap();
    let ratio = base_ratio("Cd-E1");
    let f = c["controlling"]["fallbacks"][0].as_str().unwrap();
    assert!(
        f.starts_with(&format!(
            "DC/DC Cd-E1 fixed at its base-case ratio {ratio} (carries "
        )),
        "{f}"
    );
    assert!(f.contains("DC/DC converters in power mode (Cd-E1)"), "{f}");
    // A direct solve of the same outage with Cd-E1 fixed at that ratio in the case gives the
    // same result.
    let text = std::fs::read_to_string("data/cigre_b4.toml").unwrap();
    let text = text
        .replace(
            "id = \"B2-B3\"                     # DC_B2B3 [PYF]: DCS2 ±200 kV cable",
            "id = \"B2-B3\"\nin_service = false",
        )
        .replace(
            "mode = \"power\"                   # ratio free: ideal, lossless (PYF internal R 0.96 ohm not modelled)\nratio = 0.5                      # initial guess: nominal 200/400 kV (pole to pole 400/800 kV)\np_mw = 300.0",
            &format!("mode = \"fixed\"\nratio = {ratio}\n#"),
        );
    assert!(text.contains("in_service = false") && text.contains(&format!("ratio = {ratio}")));
    let case = Temp::with("b4_b2b3_fixed.toml", text);
    let pf = json(&["solve", case.to_str().unwrap(), "--format", "json"]);
    let worst = pf["lines"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|l| l["loading_percent"].as_f64())
        .fold(0.0f64, f64::max);
    let screened = c["controlling"]["worst_loading_percent"].as_f64().unwrap();
    assert!((screened - worst).abs() < 1e-9, "{screened} vs {worst}");
    assert_eq!(
        c["controlling"]["islands"].as_u64(),
        Some(pf["islands"].as_array().unwrap().len() as u64)
    );
    assert_eq!(
        c["controlling"]["violations"].as_u64(),
        Some(pf["violations"].as_array().unwrap().len() as u64)
    );
}

#[test]
fn cli_contingency_dcdc_fallback_none_names_the_dcdc() {
    let (code, out, err) = run_lossy(&["contingency", "data/cigre_b4.toml", "--dcdc-fallback", "none"]);
    assert_eq!(code, 0, "{err}");
    // No bar when standard error is not a terminal: one information line, how the runs were
    // answered (-q: none).
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("data/cigre_b4.toml: 13 outages in ")
            && err.contains(" 3 runs on the base case's problem (its symbolic analysis reused; 0 of them solved with its factorization corrected for the line, none of their own), 2 answered by validation, 8 rebuilt, 13 the same as their outage's other run"),
        "{err}"
    );
    let (_, _, quiet) = run_lossy(&[
        "contingency",
        "data/cigre_b4.toml",
        "--dcdc-fallback",
        "none",
        "-q",
    ]);
    assert_eq!(quiet, "");
    assert!(out.contains("no voltage reference"), "{out}");
    assert!(!out.contains("invalid"), "{out}");
    assert!(
        out.contains("line B2-B3 (controlling): buses [Bm-B3, Bm-B5, Bm-E1, Bm-F1] are joined to the rest of the grid only through DC/DC converters in power mode (Cd-E1) and have no slack or droop bus, so their voltage level is undetermined: give the DC/DC converter mode \"fixed\", or add a slack or droop bus"),
        "{out}"
    );
    assert!(!out.contains("PFCs in power mode"), "{out}");
    let (code, _, err) = run_lossy(&["contingency", "data/cigre_b4.toml", "--dcdc-fallback", "maybe"]);
    assert_eq!(code, 2, "{err}");
    let (code, help, _) = run_lossy(&["contingency", "--help"]);
    assert_eq!(code, 0);
    assert!(
        help.contains("--dcdc-fallback") && help.contains("keeps its base-case ratio"),
        "{help}"
    );
}

#[test]
fn dcdc_fallback_is_a_fixed_ratio_solve_at_the_base_ratio() {
    let grid = b4();
    let opts = SolveOptions::default();
    let base = grid.solve(&opts).unwrap();
    let screen = contingency(&grid, &ContingencyOptions::default(), &opts);
    for (line, dcdc) in [
        ("B2-B3", "Cd-E1"),
        ("E1-F1", "Cd-E1"),
        ("A1-C2", "Cd-B1"),
        ("B1s-E1", "Cd-B1"),
    ] {
        let k = grid.dcdcs().iter().position(|d| d.id == dcdc).unwrap();
        let ratio = base.dcdcs[k].ratio;
        let outage = Outage::Line(line.into());
        let (run, pf) = contingency_run(&grid, &outage, true, &ContingencyOptions::default(), &opts);
        let c = screen.cases.iter().find(|c| c.outage == outage).unwrap();
        assert_eq!(run, c.controlling, "{line}");
        let pf = pf.unwrap();
        let direct = grid
            .edit(|g| {
                g.lines
                    .iter_mut()
                    .filter(|l| l.id == line)
                    .for_each(|l| l.in_service = false);
                g.dcdcs[k].mode = DcdcMode::Fixed;
                g.dcdcs[k].ratio = ratio;
            })
            .unwrap()
            .solve(&opts)
            .unwrap();
        for (a, b) in pf.buses.iter().zip(&direct.buses) {
            assert!(
                (a.v_pu - b.v_pu).abs() < 1e-9,
                "{line} {}: {} vs {}",
                a.id,
                a.v_pu,
                b.v_pu
            );
        }
        assert!((pf.dcdcs[k].ratio - ratio).abs() < 1e-12);
        assert!((pf.dcdcs[k].p_mw - direct.dcdcs[k].p_mw).abs() < 1e-6);
    }
}

/// Equal outcomes, errors, fallbacks, islands and violations; worst loadings to 1e-9.
fn assert_close(a: &ContingencyReport, b: &ContingencyReport) {
    assert_eq!(a.cases.len(), b.cases.len());
    assert_eq!(a.base, b.base);
    for (x, y) in a.cases.iter().zip(&b.cases) {
        assert_eq!(x.outage, y.outage);
        for (r, s) in [(&x.blocked, &y.blocked), (&x.controlling, &y.controlling)] {
            assert_eq!(
                (r.outcome, &r.error, &r.fallbacks, r.islands, r.violations),
                (s.outcome, &s.error, &s.fallbacks, s.islands, s.violations),
                "{:?}",
                x.outage
            );
            // Two lines in series carry the same current: the worst line of such a tie may be
            // either (A1-C2 out on DCS3: B1-E1 and D1-E1); its loading is the same to 1e-9.
            assert_eq!(r.worst_line.is_some(), s.worst_line.is_some(), "{:?}", x.outage);
            match (r.worst_loading_percent, s.worst_loading_percent) {
                (Some(p), Some(q)) => assert!((p - q).abs() <= 1e-9 * p.abs().max(1.0), "{p} vs {q}"),
                (p, q) => assert_eq!(p, q),
            }
        }
    }
}

#[test]
fn parallel_warm_screen_is_the_sequential_cold_one() {
    let opts = SolveOptions::default();
    let small = generate(&GenerateOptions::new(40, 3).with_pfcs(2)).unwrap();
    for (grid, converters) in [(dcs3(), true), (small, true), (b4(), true)] {
        let fast = ContingencyOptions {
            converters,
            ..Default::default()
        };
        let cold = ContingencyOptions {
            parallel: false,
            warm_start: false,
            ..fast
        };
        let sequential_warm = ContingencyOptions {
            parallel: false,
            ..fast
        };
        let done = std::sync::atomic::AtomicUsize::new(0);
        let a = contingency_with_progress(&grid, &fast, &opts, &|k| {
            done.fetch_add(k, std::sync::atomic::Ordering::Relaxed);
        });
        assert_eq!(done.into_inner(), outages(&grid, &fast).len());
        assert_eq!(a.cases.len(), outages(&grid, &fast).len());
        // The order and the results do not depend on the threads.
        assert_eq!(a, contingency(&grid, &sequential_warm, &opts), "{}", grid.name());
        // Nor on the warm start, to the solver's tolerance.
        assert_close(&a, &contingency(&grid, &cold, &opts));
    }
}

#[test]
fn dcdc_fallback_none_keeps_the_error() {
    let grid = b4();
    let none = ContingencyOptions {
        dcdc_fallback: DcdcFallback::None,
        ..Default::default()
    };
    let r = contingency(&grid, &none, &SolveOptions::default());
    let c = r.cases.iter().find(|c| c.outage.id() == "A1-C2").unwrap();
    assert_eq!(c.controlling.outcome, "no voltage reference");
    assert!(c.controlling.fallbacks.is_empty());
    assert!(c
        .controlling
        .error
        .as_deref()
        .unwrap()
        .contains("DC/DC converters in power mode (Cd-B1, Cd-E1)"));
    assert_eq!(DcdcFallback::default().keyword(), "keep-ratio");
}

#[test]
fn reused_runs_are_the_rebuilt_runs_bit_for_bit() {
    let opts = SolveOptions::default();
    let cases = [
        dcs3(),
        b4(),
        // PFCs and DC/DC converters in one case.
        b4_with_pfc(),
        // Outages that split an island with a slack on each side, leave a bus without one, and
        // take out a PFC's controlled line.
        generate(&GenerateOptions::new(60, 3).with_pfcs(2)).unwrap(),
        // No PFC: an outage's two runs are one.
        generate(&GenerateOptions::new(60, 3)).unwrap(),
    ];
    let mut work = ScreenWork::default();
    let (mut splits, mut orphans, mut fallbacks) = (0, 0, 0);
    for grid in &cases {
        for converters in [false, true] {
            // Bit for bit: each reused run factors its own Jacobian (the base case's corrected
            // for the line gives the same to the tolerance only, tested below).
            let reuse = ContingencyOptions {
                converters,
                reuse_factorization: false,
                ..Default::default()
            };
            let rebuild = ContingencyOptions {
                reuse: false,
                ..reuse
            };
            let a = contingency(grid, &reuse, &opts);
            let b = contingency(grid, &rebuild, &opts);
            assert_eq!(a.base, b.base, "{}", grid.name());
            assert_eq!(a.cases.len(), b.cases.len());
            for (x, y) in a.cases.iter().zip(&b.cases) {
                // Equal, bit for bit: outcomes, errors, fallbacks, islands, violations, loadings.
                assert_eq!(x, y, "{}: {:?}", grid.name(), x.outage);
                for r in [&x.blocked, &x.controlling] {
                    splits += usize::from(r.converged && r.islands_created > Some(0));
                    orphans += usize::from(r.outcome == RunOutcome::IslandedWithoutSlack);
                    fallbacks += usize::from(!r.fallbacks.is_empty());
                }
            }
            assert_eq!((b.work.reused, b.work.invalid), (0, 0), "{}", grid.name());
            let runs = |w: &ScreenWork| w.reused + w.invalid + w.rebuilt + w.shared;
            assert_eq!(runs(&a.work), 2 * a.cases.len());
            assert_eq!(runs(&b.work), 2 * b.cases.len());
            work.reused += a.work.reused;
            work.invalid += a.work.invalid;
            work.rebuilt += a.work.rebuilt;
            work.shared += a.work.shared;
        }
    }
    // Every way of answering a run was taken, and the cases cover what each way must handle.
    assert!(
        work.reused > 0 && work.invalid > 0 && work.rebuilt > 0 && work.shared > 0,
        "{work:?}"
    );
    assert!(
        splits > 0 && orphans > 0 && fallbacks > 0,
        "{splits} {orphans} {fallbacks}"
    );
}

/// Across generated grids of several sizes, seeds and PFC counts (the blocked runs and the
/// controlling ones; islands, splits and fallbacks among them; each factorization kind), the screen on the corrected base
/// factorization is the screen where each run factors its own Jacobian, to the tolerance.
#[test]
fn the_corrected_factorization_agrees_across_generated_grids() {
    let opts = SolveOptions::default();
    let mut corrected = 0;
    // Seeds 1-8: the symmetric LDLᵀ, the eliminated one (PFCs in series with their lines) and
    // the bordered one (odd seeds measure at the far end); seed 9, with 12 PFCs measured at the
    // far end: the sparse LU; seed 10, with 12 in series: the eliminated LDLᵀ.
    for seed in 1..=10u64 {
        let buses = 30 + 17 * seed as usize;
        let pfcs = if seed >= 9 { 12 } else { (seed % 3) as usize };
        let grid = generate(&GenerateOptions::new(buses, seed).with_pfcs(pfcs)).unwrap();
        let grid = if seed % 2 == 1 {
            measured_at_far_end(&grid)
        } else {
            grid
        };
        let fast = ContingencyOptions::default();
        let own = ContingencyOptions {
            reuse_factorization: false,
            ..fast
        };
        let a = contingency(&grid, &fast, &opts);
        assert_close(&a, &contingency(&grid, &own, &opts));
        corrected += a.work.factorization_reused;
        let problem = hvdcflow::Problem::from_network(hvdcflow::Network::from_grid(&grid));
        let ws = problem.workspace(hvdcflow::SolverKind::Auto);
        if pfcs > 0 {
            assert_eq!(ws.is_eliminated(), seed % 2 == 0, "seed {seed}");
            assert_eq!(ws.is_bordered(), seed % 2 == 1 && pfcs < 12, "seed {seed}");
        }
        if seed >= 9 {
            assert!(ws.is_sparse() && !ws.is_symmetric());
            assert!(a.work.factorization_reused > 0, "{:?}", a.work);
        }
    }
    assert!(corrected > 1000, "{corrected}");
}

#[test]
fn the_base_factorization_corrected_for_each_line_gives_the_rebuilt_runs_to_the_tolerance() {
    let opts = SolveOptions::default();
    let cases = [
        generate(&GenerateOptions::new(60, 3)).unwrap(),
        generate(&GenerateOptions::new(60, 3).with_pfcs(2)).unwrap(),
        generate(&GenerateOptions::new(200, 1)).unwrap(),
    ];
    let mut corrected = 0;
    for grid in &cases {
        let fast = ContingencyOptions::default();
        let own = ContingencyOptions {
            reuse_factorization: false,
            ..fast
        };
        let rebuild = ContingencyOptions { reuse: false, ..fast };
        let a = contingency(grid, &fast, &opts);
        assert_close(&a, &contingency(grid, &rebuild, &opts));
        let b = contingency(grid, &own, &opts);
        assert_close(&a, &b);
        assert_eq!(b.work.factorization_reused, 0);
        // The same runs are reused; most need no factorization of their own.
        assert_eq!((a.work.reused, a.work.rebuilt), (b.work.reused, b.work.rebuilt));
        assert!(a.work.factorization_reused <= a.work.reused);
        corrected += a.work.factorization_reused;
    }
    assert!(corrected > 100, "{corrected}");
}

#[test]
fn an_outage_beyond_the_loadability_has_its_own_outcome() {
    // The generated 200-bus grid (seed 4) without converter bus B51 cannot carry its set-points
    // (tests/solver/limits.rs: an independent continuation finds the nose at 93.64 % of them);
    // the run says so in its outcome, not as `failed`, and the error gives the fraction.
    let grid = generate(&GenerateOptions::new(200, 4)).unwrap();
    let outage = Outage::Bus("B51".into());
    let (run, pf) = contingency_run(
        &grid,
        &outage,
        true,
        &ContingencyOptions::default(),
        &SolveOptions::default(),
    );
    assert!(pf.is_none() && !run.converged);
    assert_eq!(run.outcome, RunOutcome::BeyondLoadability);
    assert_eq!(run.outcome.keyword(), "beyond loadability");
    let error = run.error.unwrap();
    assert!(
        error.starts_with("no power flow solution: the set-points are beyond the grid's loadability")
            && error.contains("solves up to 93.5 %"),
        "{error}"
    );
    // Another outage of the same grid still converges.
    let (run, _) = contingency_run(
        &grid,
        &Outage::Line(grid.lines()[0].id.clone()),
        true,
        &ContingencyOptions::default(),
        &SolveOptions::default(),
    );
    assert_eq!(run.outcome, RunOutcome::Converged);
}
