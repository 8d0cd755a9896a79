//! Planning studies: sweep, place, contingency (library and CLI), on the paper's DCS3 case and on
//! a generated 200-bus grid.

use hvdcflow::studies::plot::{HELD_LABEL, LOADING_CAPTION};
use hvdcflow::studies::{
    candidate_grid, contingency, place, sweep, sweep_svg, sweep_with_progress, ContingencyOptions,
    PlaceError, PlaceOptions, PlotError, SweepError, SweepQuantity, SweepSpec, SWEEP_CHUNK_LEN,
};
use hvdcflow::{generate, parse_case, GenerateOptions, Grid, PfcOverride, PfcSetting, SolveOptions};

use crate::common::cli::run_lossy;
use crate::common::temp::Temp;
use crate::common::{dcs3, dcs3_text};

fn gen200() -> Grid {
    generate(&GenerateOptions::new(200, 1).with_pfcs(4)).unwrap()
}

fn opts() -> SolveOptions {
    SolveOptions::default()
}

fn spec(pfc: &str, quantity: SweepQuantity, from: f64, to: f64, steps: usize) -> SweepSpec {
    SweepSpec {
        pfc: pfc.into(),
        quantity,
        from,
        to,
        steps,
    }
}

fn close(a: Option<f64>, b: Option<f64>, tol: f64) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => (x - y).abs() <= tol * (1.0 + y.abs()),
        (None, None) => true,
        _ => false,
    }
}

// ---------------------------------------------------------------- sweep

#[test]
fn sweep_points_match_independent_solves() {
    let grid = dcs3();
    let s = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.2, 0.8, 7), &opts()).unwrap();
    assert_eq!(s.points.len(), 7);
    for p in &s.points {
        assert!(p.converged, "{p:?}");
        let g = grid
            .with_override(&PfcOverride {
                id: "SPDC-1".into(),
                setting: PfcSetting::TargetPu(p.value),
            })
            .unwrap();
        let pf = g.solve(&opts()).unwrap();
        let r = pf.pfc("SPDC-1").unwrap();
        assert!(close(p.n_h, Some(r.n_h), 1e-9), "{} vs {}", p.n_h.unwrap(), r.n_h);
        assert!(close(p.converter_mw, Some(r.converter_mw), 1e-8));
        assert!(close(p.losses_mw, Some(pf.losses_mw), 1e-9));
        assert!(close(p.p_line_mw, Some(p.value * 500.0), 1e-9));
        for (x, l) in p.loading_percent.iter().zip(&pf.lines) {
            assert!(close(*x, l.loading_percent, 1e-9));
        }
    }
    // The paper's Table III point.
    assert!((s.points[3].n_h.unwrap() - (-0.0019749)).abs() < 1e-6);
    // Warm starts: after the first, points take fewer iterations than a cold start needs.
    assert!(s.points[1..].iter().all(|p| p.iterations <= 3));
}

#[test]
fn reverse_sweep_gives_the_same_points() {
    let grid = dcs3();
    let fwd = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.1, 0.9, 41), &opts()).unwrap();
    let rev = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.9, 0.1, 41), &opts()).unwrap();
    for (a, b) in fwd.points.iter().zip(rev.points.iter().rev()) {
        assert_eq!(a.value, b.value);
        assert!(a.converged && b.converged);
        assert!((a.n_h.unwrap() - b.n_h.unwrap()).abs() < 1e-10);
        assert!((a.losses_mw.unwrap() - b.losses_mw.unwrap()).abs() < 1e-10 * 500.0);
        assert!((a.slack_mw.unwrap() - b.slack_mw.unwrap()).abs() < 1e-10 * 500.0);
        for (x, y) in a.loading_percent.iter().zip(&b.loading_percent) {
            assert!((x.unwrap() - y.unwrap()).abs() < 1e-8);
        }
    }
}

#[test]
fn mw_sweep_equals_pu_sweep_and_n_h_sweep_hits_table_ii() {
    let grid = dcs3();
    let pu = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.3, 0.6, 4), &opts()).unwrap();
    let mw = sweep(
        &grid,
        &spec("SPDC-1", SweepQuantity::PMw, 150.0, 300.0, 4),
        &opts(),
    )
    .unwrap();
    for (a, b) in pu.points.iter().zip(&mw.points) {
        assert!(close(a.n_h, b.n_h, 1e-10));
    }
    // n_H = 0 is Table II (the blocked state); ±0.01 moves the controlled line's flow oppositely.
    let nh = sweep(&grid, &spec("SPDC-1", SweepQuantity::NH, -0.01, 0.01, 3), &opts()).unwrap();
    assert!(nh.points.iter().all(|p| p.converged));
    assert_eq!(nh.points[1].n_h, Some(0.0));
    let blocked = grid
        .with_override(&"SPDC-1=blocked".parse::<PfcOverride>().unwrap())
        .unwrap()
        .solve(&opts())
        .unwrap();
    assert!(close(nh.points[1].losses_mw, Some(blocked.losses_mw), 1e-10));
    let (lo, hi) = (nh.points[0].p_line_mw.unwrap(), nh.points[2].p_line_mw.unwrap());
    let mid = nh.points[1].p_line_mw.unwrap();
    assert!((lo - mid) * (hi - mid) < 0.0, "{lo} {mid} {hi}");
}

#[test]
fn failed_points_are_reported_not_dropped() {
    let grid = dcs3();
    // Targets beyond n_h_max: converged, held at the limit, target not met.
    let s = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.4, 40.0, 3), &opts()).unwrap();
    assert_eq!(s.points.len(), 3);
    assert!(s.points.iter().all(|p| p.converged));
    assert_eq!(s.points[0].target_met, Some(true));
    assert_eq!(s.points[1].target_met, Some(false));
    assert!(s.points[1].at_limit.is_some());
    assert!(s.points[1].violations.unwrap() > 0);
    // A solve that fails (one Newton iteration allowed from a cold start): reported, not dropped.
    let one = SolveOptions {
        max_iterations: 1,
        ..SolveOptions::default()
    };
    let s = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.2, 0.8, 3), &one).unwrap();
    assert_eq!(s.points.len(), 3);
    assert!(!s.points[0].converged);
    assert!(
        s.points[0].error.as_deref().unwrap().contains("converge"),
        "{:?}",
        s.points[0].error
    );
    assert_eq!(s.points[0].n_h, None);
    // 1 + n_H <= 0 is a failed point too.
    let s = sweep(&grid, &spec("SPDC-1", SweepQuantity::NH, -1.5, 0.0, 4), &opts()).unwrap();
    assert!(!s.points[0].converged && s.points[0].error.as_deref().unwrap().contains("1 + n_h"));
    assert!(s.points[3].converged);
    // The CSV keeps every point, with empty fields for the failed ones.
    let csv = s.to_csv();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 5);
    let n = rows[0].split(',').count();
    assert!(rows.iter().all(|r| r.split(',').count() == n), "{csv}");
    assert!(rows[1].starts_with("-1.5,false,0,,"));
}

#[test]
fn sweep_argument_errors() {
    let grid = dcs3();
    let e = |s: SweepSpec| sweep(&grid, &s, &opts()).unwrap_err();
    assert!(matches!(
        e(spec("nope", SweepQuantity::PPu, 0.0, 1.0, 2)),
        SweepError::UnknownPfc(_)
    ));
    assert!(matches!(
        e(spec("SPDC-1", SweepQuantity::PPu, 0.0, 1.0, 0)),
        SweepError::BadRange(_)
    ));
    assert!(matches!(
        e(spec("SPDC-1", SweepQuantity::PPu, f64::NAN, 1.0, 2)),
        SweepError::BadRange(_)
    ));
    assert!(matches!(
        e(spec("SPDC-1", SweepQuantity::PPu, 0.0, 1.0, 10_000_000)),
        SweepError::BadRange(_)
    ));
    // A power sweep of a PFC without a controlled line is invalid.
    let mut text = dcs3_text().replace("mode = \"power\"", "mode = \"blocked\"");
    text = text
        .replace("line = \"B1-B4s\"", "")
        .replace("at = \"Bb-B4s\"", "");
    text = text.replace("p_target_pu = 0.5", "").replace("n_h = 0.0 ", "");
    let g = parse_case(&text, "x").unwrap();
    assert!(matches!(
        sweep(&g, &spec("SPDC-1", SweepQuantity::PPu, 0.0, 1.0, 2), &opts()),
        Err(SweepError::Invalid(_))
    ));
    // ... while an n_H sweep of it works.
    assert!(sweep(&g, &spec("SPDC-1", SweepQuantity::NH, 0.0, 0.01, 2), &opts()).is_ok());
}

#[test]
fn sweep_on_generated_grid() {
    let grid = gen200();
    let pfc = grid.pfcs()[0].clone();
    let id = pfc.id.clone();
    let target = match pfc.mode {
        hvdcflow::PfcMode::Power { p_target_mw } => p_target_mw,
        _ => panic!("generated PFCs are in power mode"),
    };
    let s = sweep(
        &grid,
        &spec(&id, SweepQuantity::PMw, target - 20.0, target + 20.0, 5),
        &opts(),
    )
    .unwrap();
    for p in &s.points {
        assert!(p.converged, "{p:?}");
        let g = grid
            .with_override(&PfcOverride {
                id: id.clone(),
                setting: PfcSetting::TargetMw(p.value),
            })
            .unwrap();
        let pf = g.solve(&opts()).unwrap();
        assert!(close(p.n_h, Some(pf.pfc(&id).unwrap().n_h), 1e-8));
        assert!(close(p.losses_mw, Some(pf.losses_mw), 1e-8));
    }
}

#[test]
fn sweep_plot_is_an_svg_with_labelled_axes() {
    let grid = dcs3();
    let s = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.0, 1.0, 21), &opts()).unwrap();
    let svg = sweep_svg(&s).unwrap();
    assert!(svg.starts_with("<svg"));
    for label in [
        "n_H (pu of V_input)",
        "converter |dV·I| (MW)",
        "loading (%)",
        "target of SPDC-1 (pu)",
    ] {
        assert!(svg.contains(label), "missing {label}");
    }
    // The 3 most loaded lines are in the legend.
    for line in ["A1-C2", "D1-E1", "B1-E1"] {
        assert!(svg.contains(line), "missing {line}");
    }
    // Nothing converged: no plot.
    let bad = sweep(&grid, &spec("SPDC-1", SweepQuantity::NH, -2.0, -1.5, 2), &opts()).unwrap();
    assert!(matches!(sweep_svg(&bad), Err(PlotError::NoData)));
}

// ---------------------------------------------------------------- place

/// Checks a candidate's linear estimate against a full re-solve with the candidate PFC in power
/// mode at the shifted target.
fn check_linear(grid: &Grid, line: &str, end: &str, shift_mw: f64, tol: f64) {
    let r = place(
        grid,
        &PlaceOptions {
            shift_mw,
            lines: Some(vec![line.to_string()]),
        },
        &opts(),
    )
    .unwrap();
    let c = r.candidates.iter().find(|c| c.end == end).unwrap();
    let n_lin = c.n_h.unwrap_or_else(|| panic!("no estimate: {:?}", c.note));
    let (g, pfc, _) = candidate_grid(grid, line, end, c.p_line_mw + shift_mw).unwrap();
    let pf = g.solve(&opts()).unwrap();
    let p = pf.pfc(&pfc).unwrap();
    assert!(
        ((n_lin - p.n_h) / p.n_h).abs() < tol,
        "{line} at {end}: linear {n_lin}, re-solved {}",
        p.n_h
    );
    assert!(((c.converter_mw.unwrap() - p.converter_mw) / p.converter_mw).abs() < 2.0 * tol);
    let base = grid.solve(&opts()).unwrap();
    let d_loss = pf.losses_mw - base.losses_mw;
    // Losses are quadratic: the linear term within a few % plus the quadratic remainder.
    assert!(
        (c.d_losses_mw.unwrap() - d_loss).abs() < 0.05 * d_loss.abs() + 1e-3,
        "losses: linear {}, re-solved {d_loss}",
        c.d_losses_mw.unwrap()
    );
    let w = r.worst_line.as_deref().unwrap();
    let d_worst = pf.line(w).unwrap().loading_percent.unwrap() - r.worst_loading_percent.unwrap();
    assert!(
        (c.d_worst_loading_percent.unwrap() - d_worst).abs() < 0.05 * d_worst.abs() + 1e-3,
        "worst line: linear {}, re-solved {d_worst}",
        c.d_worst_loading_percent.unwrap()
    );
}

#[test]
fn place_linear_estimate_matches_resolve_on_dcs3() {
    let grid = dcs3();
    for (line, end) in [
        ("A1-C2", "Bb-C2"),
        ("C2-D1", "Bb-D1"),
        ("B1-E1", "Bb-B1"),
        ("A1-B1", "Bb-A1"),
    ] {
        check_linear(&grid, line, end, 5.0, 0.02);
        check_linear(&grid, line, end, -5.0, 0.02);
    }
}

#[test]
fn place_ranks_and_reports_uncontrollable_candidates() {
    let grid = dcs3();
    let r = place(&grid, &PlaceOptions::default(), &opts()).unwrap();
    assert_eq!(r.candidates.len(), 16);
    let with: Vec<f64> = r.candidates.iter().filter_map(|c| c.n_h).map(f64::abs).collect();
    assert!(with.windows(2).all(|w| w[0] <= w[1]), "{with:?}");
    // Estimates first, the rest last, each with its reason.
    let first_none = r.candidates.iter().position(|c| c.n_h.is_none()).unwrap();
    assert!(r.candidates[first_none..]
        .iter()
        .all(|c| c.n_h.is_none() && c.note.is_some()));
    // The radial line B2-B4 (Bb-B2 hangs on it alone) cannot be controlled.
    assert!(r
        .candidates
        .iter()
        .filter(|c| c.line == "B2-B4")
        .all(|c| c.n_h.is_none()));
    // The case's own split bus: a PFC there gives about the paper's n_H per 50 MW.
    let csv = r.to_csv();
    assert_eq!(csv.lines().count(), 17);
    assert!(r.to_table().contains("rank"));
    assert!(matches!(
        place(
            &grid,
            &PlaceOptions {
                shift_mw: f64::INFINITY,
                lines: None
            },
            &opts()
        ),
        Err(PlaceError::BadShift(_))
    ));
    assert!(matches!(
        place(
            &grid,
            &PlaceOptions {
                shift_mw: 1.0,
                lines: Some(vec!["zz".into()])
            },
            &opts()
        ),
        Err(PlaceError::UnknownLine(_))
    ));
    // A base case that does not solve.
    let one = SolveOptions {
        max_iterations: 1,
        ..SolveOptions::default()
    };
    assert!(matches!(
        place(&grid, &PlaceOptions::default(), &one),
        Err(PlaceError::Base(_))
    ));
}

#[test]
fn place_on_generated_grid() {
    let grid = gen200();
    // The first few meshed lines: a linear estimate that a re-solve confirms.
    let base = grid.solve(&opts()).unwrap();
    let mut checked = 0;
    for l in grid.lines().iter().take(40) {
        let r = place(
            &grid,
            &PlaceOptions {
                shift_mw: 5.0,
                lines: Some(vec![l.id.clone()]),
            },
            &opts(),
        )
        .unwrap();
        if let Some(c) = r.candidates.first().filter(|c| c.n_h.is_some()) {
            check_linear(&grid, &c.line, &c.end, 5.0, 0.03);
            checked += 1;
            if checked == 3 {
                break;
            }
        }
    }
    assert_eq!(checked, 3);
    assert!(base.converged);
}

// ---------------------------------------------------------------- contingency

#[test]
fn contingency_on_dcs3() {
    let grid = dcs3();
    let r = contingency(
        &grid,
        &ContingencyOptions {
            converters: true,
            ..Default::default()
        },
        &opts(),
    );
    assert!(r.base.converged);
    let lines = grid.lines().len();
    assert_eq!(r.cases.len(), lines + 5); // A1 (slack), B1, B2, C2, D1 (converters)
    let case = |id: &str| r.cases.iter().find(|c| c.outage.id() == id).unwrap();
    // The controlled line out: the PFC falls back to blocked, and both runs agree.
    let c = case("B1-B4s");
    assert!(c.controlling.converged && c.controlling.fallbacks[0].starts_with("SPDC-1 blocked"));
    assert_eq!(
        c.blocked.worst_loading_percent,
        c.controlling.worst_loading_percent
    );
    // B2-B4 is Bb-B2's only line: islanded without slack (an outcome, not a crash).
    let c = case("B2-B4");
    assert_eq!(c.blocked.outcome, "islanded without slack");
    assert_eq!(c.controlling.outcome, "islanded without slack");
    assert!(c.controlling.error.as_deref().unwrap().contains("Bb-B2"));
    // The slack out: the rest has no slack.
    assert_eq!(case("Bb-A1").controlling.outcome, "islanded without slack");
    // A1-B4 out leaves SPDC-1 bounding a section without a slack: it falls back, reported.
    let c = case("A1-B4");
    assert!(c.controlling.converged);
    assert!(c.controlling.fallbacks[0].contains("SPDC-1"));
    // A1-C2 out: the blocked run matches a hand-made blocked, outaged grid.
    let c = case("A1-C2");
    let hvdcflow::GridParts {
        name,
        bases,
        buses,
        lines: mut lines_v,
        mut pfcs,
        dcdcs,
        ..
    } = grid.clone().into_parts();
    lines_v
        .iter_mut()
        .filter(|l| l.id == "A1-C2")
        .for_each(|l| l.in_service = false);
    pfcs.iter_mut().for_each(|p| p.mode = hvdcflow::PfcMode::Blocked);
    let g = Grid::with_dcdcs(name, bases, buses, lines_v, pfcs, dcdcs).unwrap();
    let pf = g.solve(&opts()).unwrap();
    let worst = pf
        .lines
        .iter()
        .filter_map(|l| l.loading_percent)
        .fold(0.0f64, f64::max);
    assert!((c.blocked.worst_loading_percent.unwrap() - worst).abs() < 1e-9);
    assert!(c.controlling.converged && c.controlling.fallbacks.is_empty());
    // Renderings: one CSV row per run.
    let csv = r.to_csv();
    assert_eq!(csv.lines().count(), 1 + 2 * r.cases.len());
    let n = csv.lines().next().unwrap().split(',').count();
    assert!(csv.lines().all(|l| l.split(',').count() >= n));
    assert!(r.to_table().contains("islanded without slack"));
    assert!(r.to_json().contains("\"outage\""));
    // Without --converters: lines only.
    let r = contingency(&grid, &ContingencyOptions::default(), &opts());
    assert_eq!(r.cases.len(), lines);
}

#[test]
fn contingency_violations_are_counted() {
    // Tighten the ratings so that an outage overloads a line.
    let text = dcs3_text().replace("rated_current_ka = 2.265", "rated_current_ka = 1.2");
    let grid = parse_case(&text, "tight").unwrap();
    let r = contingency(&grid, &ContingencyOptions::default(), &opts());
    assert_eq!(r.base.violations, Some(0));
    let c = r.cases.iter().find(|c| c.outage.id() == "D1-E1").unwrap();
    assert!(c.blocked.violations.unwrap() >= 1, "{:?}", c.blocked);
    assert!(c.blocked.worst_loading_percent.unwrap() > 100.0);
}

#[test]
fn contingency_on_generated_grid() {
    let grid = gen200();
    let r = contingency(&grid, &ContingencyOptions::default(), &opts());
    assert!(r.base.converged);
    assert_eq!(r.cases.len(), grid.lines().len());
    for c in &r.cases {
        for run in [&c.blocked, &c.controlling] {
            assert!(run.converged || run.error.is_some(), "{c:?}");
            assert!(!run.outcome.keyword().is_empty());
        }
    }
    // Most outages of a meshed grid solve.
    let ok = r.cases.iter().filter(|c| c.controlling.converged).count();
    assert!(ok * 2 > r.cases.len(), "{ok} of {}", r.cases.len());
}

// ---------------------------------------------------------------- CLI

#[test]
fn cli_sweep_place_contingency() {
    let dir = Temp::new("studies");
    let d = dir.to_str().unwrap();
    let svg = dir.join("s.svg");
    let (code, out, err) = sweep_cli(
        &[
            &DCS3_SWEEP[..],
            &[
                "--format",
                "csv",
                "--output-dir",
                d,
                "--plot",
                svg.to_str().unwrap(),
            ][..],
        ]
        .concat(),
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 6);
    assert_eq!(std::fs::read_to_string(dir.join("sweep.csv")).unwrap(), out);
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let (code, out, _) = run_lossy(&[
        "sweep",
        "data/cigre_dcs3.toml",
        "--pfc",
        "SPDC-1",
        "--from",
        "-0.01",
        "--to",
        "0.01",
        "--steps",
        "3",
        "--quantity",
        "n_h",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["points"].as_array().unwrap().len(), 3);
    assert_eq!(v["exit_status"], 0);
    // A failed point (1 + n_H <= 0): exit 3, still reported.
    let (code, out, err) = run_lossy(&[
        "sweep",
        "data/cigre_dcs3.toml",
        "--pfc",
        "SPDC-1",
        "--from=-1.5",
        "--to",
        "0",
        "--steps",
        "2",
        "--quantity",
        "n_h",
        "--format",
        "csv",
    ]);
    assert_eq!(code, 3, "{err}");
    assert_eq!(out.lines().count(), 3);
    assert!(err.contains("1 of 2 sweep points"));
    // Usage errors: unknown PFC (2), bad quantity (2), unreadable case (1).
    let (code, _, err) = run_lossy(&[
        "sweep",
        "data/cigre_dcs3.toml",
        "--pfc",
        "X",
        "--from",
        "0",
        "--to",
        "1",
        "--steps",
        "2",
    ]);
    assert_eq!(code, 2, "{err}");
    let (code, _, _) = run_lossy(&[
        "sweep",
        "data/cigre_dcs3.toml",
        "--pfc",
        "SPDC-1",
        "--from",
        "0",
        "--to",
        "1",
        "--steps",
        "2",
        "--quantity",
        "volts",
    ]);
    assert_eq!(code, 2);
    let (code, _, _) = run_lossy(&["place", "/nonexistent.toml"]);
    assert_eq!(code, 1);
    let (code, out, _) = run_lossy(&[
        "place",
        "data/cigre_dcs3.toml",
        "--shift-mw",
        "-20",
        "--format",
        "csv",
    ]);
    assert_eq!(code, 0);
    assert_eq!(out.lines().count(), 17);
    let (code, out, _) = run_lossy(&["contingency", "data/cigre_dcs3.toml", "--converters"]);
    assert_eq!(code, 0);
    assert!(out.contains("islanded without slack"));
    let (code, out, _) = run_lossy(&["contingency", "data/cigre_dcs3.toml", "--format", "json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["cases"].as_array().unwrap().len(), 8);
}

#[test]
fn current_sweep_holds_the_line_current() {
    let grid = dcs3();
    let s = sweep(&grid, &spec("SPDC-1", SweepQuantity::IKa, 0.2, 0.4, 3), &opts()).unwrap();
    for p in &s.points {
        assert!(p.converged, "{p:?}");
        // Received at Bb-B4s, the line's `to` end: i_ka (from → to) is the target.
        let g = hvdcflow::Grid::with_dcdcs(
            "x",
            grid.bases(),
            grid.buses().to_vec(),
            grid.lines().to_vec(),
            grid.pfcs()
                .iter()
                .cloned()
                .map(|mut q| {
                    q.mode = hvdcflow::PfcMode::Current { i_target_ka: p.value };
                    q
                })
                .collect(),
            vec![],
        )
        .unwrap();
        let pf = g.solve(&opts()).unwrap();
        assert!((pf.line("B1-B4s").unwrap().i_ka - p.value).abs() < 1e-9);
        assert!(close(p.n_h, Some(pf.pfc("SPDC-1").unwrap().n_h), 1e-9));
    }
}

// ---------------------------------------------------------------- sweep: issue 13 (items 5–7)

/// Runs `sweep` through the binary.
fn sweep_cli(args: &[&str]) -> (i32, String, String) {
    let mut all = vec!["sweep"];
    all.extend_from_slice(args);
    run_lossy(&all)
}

const DCS3_SWEEP: [&str; 9] = [
    "data/cigre_dcs3.toml",
    "--pfc",
    "SPDC-1",
    "--from",
    "0.3",
    "--to",
    "0.7",
    "--steps",
    "5",
];

#[test]
fn sweep_in_parallel_is_the_one_thread_run_and_reports_progress() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let grid = dcs3();
    // Four chunks, the last one partial.
    let s = spec("SPDC-1", SweepQuantity::PPu, 0.0, 1.0, 3 * SWEEP_CHUNK_LEN + 17);
    let done = AtomicUsize::new(0);
    let calls = AtomicUsize::new(0);
    let par = sweep_with_progress(&grid, &s, &opts(), &|n| {
        done.fetch_add(n, Ordering::Relaxed);
        calls.fetch_add(1, Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(done.load(Ordering::Relaxed), s.steps);
    assert!(calls.load(Ordering::Relaxed) > 4, "progress in batches, not once");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let one = pool.install(|| sweep(&grid, &s, &opts()).unwrap());
    assert!(par.points.iter().all(|p| p.converged));
    assert_eq!(par, one, "bitwise the same points");
    assert_eq!(par.to_csv(), one.to_csv());
    // Every point is the point of a plain warm-started run to the solver tolerance.
    let short = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.0, 1.0, 5), &opts()).unwrap();
    for (k, p) in short.points.iter().enumerate() {
        let q = &par.points[k * (s.steps - 1) / 4];
        assert_eq!(p.value, q.value);
        assert!(close(p.n_h, q.n_h, 1e-9) && close(p.losses_mw, q.losses_mw, 1e-9));
    }
    // Through the binary: one thread and two print the same CSV byte for byte.
    let steps = (2 * SWEEP_CHUNK_LEN + 5).to_string();
    let csv_with = |threads: &str| {
        let out = crate::common::cli::bin()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "sweep",
                "data/cigre_dcs3.toml",
                "--pfc",
                "SPDC-1",
                "--from",
                "0.2",
            ])
            .args(["--to", "0.8", "--steps", steps.as_str(), "--format", "csv"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0));
        out.stdout
    };
    assert_eq!(csv_with("1"), csv_with("2"));
}

#[test]
fn sweep_with_plot_still_prints_the_table() {
    let (code, table, _) = sweep_cli(&DCS3_SWEEP);
    assert_eq!(code, 0);
    assert!(table.contains("sweep of pfc SPDC-1"), "{table}");
    let svg = Temp::new("table.svg");
    let mut args = DCS3_SWEEP.to_vec();
    args.extend(["--plot", svg.path()]);
    let (code, out, err) = sweep_cli(&args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out, table, "--plot adds a file, the table is still printed");
    assert!(err.contains("wrote"), "{err}");
    assert!(std::fs::read_to_string(&svg.0).unwrap().starts_with("<svg"));
    // --quiet silences the information line, not the output.
    args.push("--quiet");
    let (code, out, err) = sweep_cli(&args);
    assert_eq!((code, out.as_str(), err.as_str()), (0, table.as_str(), ""));
    // What --format says, with the plot.
    let (code, out, _) = sweep_cli(&[&args[..], &["--format", "csv"][..]].concat());
    assert_eq!(code, 0);
    assert!(out.starts_with("p_target_pu,converged,"), "{out}");
    // -o FILE takes the table; --output-dir alone still writes files only.
    let o = Temp::new("table.txt");
    let (code, out, _) = sweep_cli(&[&args[..], &["-o", o.path()][..]].concat());
    assert_eq!((code, out.as_str()), (0, ""));
    assert_eq!(std::fs::read_to_string(&o.0).unwrap(), table);
    let dir = Temp::new("plotdir");
    let (code, out, _) = sweep_cli(&[&args[..], &["--output-dir", dir.path()][..]].concat());
    assert_eq!((code, out.as_str()), (0, ""));
    assert!(dir.join("sweep.csv").exists());
}

#[test]
fn sweep_plot_marks_the_points_held_at_a_limit() {
    // dcs3_limits.toml rates SPDC-1's converter at 0.4 MW: the rating binds from about 0.4 pu.
    let case = "tests/golden/cases/dcs3_limits.toml";
    let grid = hvdcflow::load_case(case).unwrap();
    let s = sweep(&grid, &spec("SPDC-1", SweepQuantity::PPu, 0.3, 0.7, 9), &opts()).unwrap();
    assert!(s.points.iter().all(|p| p.converged));
    let held = s.points.iter().filter(|p| p.at_limit.is_some()).count();
    assert!(
        held > 0 && held < s.points.len(),
        "some points held, some not: {held}"
    );
    let svg = sweep_svg(&s).unwrap();
    assert!(svg.contains(HELD_LABEL), "legend entry of the held points");
    // Without a binding limit there is no such entry.
    let free = sweep(&dcs3(), &spec("SPDC-1", SweepQuantity::PPu, 0.3, 0.7, 9), &opts()).unwrap();
    assert!(free.points.iter().all(|p| p.at_limit.is_none()));
    assert!(!sweep_svg(&free).unwrap().contains(HELD_LABEL));
    // Through the binary.
    let file = Temp::new("held.svg");
    let (code, _, err) = sweep_cli(&[
        case,
        "--pfc",
        "SPDC-1",
        "--from",
        "0.3",
        "--to",
        "0.7",
        "--steps",
        "9",
        "--plot",
        file.path(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let svg = std::fs::read_to_string(&file.0).unwrap();
    assert!(svg.contains(HELD_LABEL) && svg.contains(LOADING_CAPTION));
}

#[test]
fn sweep_plot_keeps_the_line_most_loaded_at_the_start() {
    // A hand-made sweep: line "falls" is the most loaded at the start, then falls below three
    // lines that rise higher than it ever was.
    let lines: Vec<String> = ["falls", "r1", "r2", "r3", "flat"].map(String::from).to_vec();
    let mut base = sweep(&dcs3(), &spec("SPDC-1", SweepQuantity::PPu, 0.4, 0.6, 3), &opts()).unwrap();
    base.lines = lines;
    for (k, p) in base.points.iter_mut().enumerate() {
        let x = k as f64;
        p.loading_percent = vec![
            Some(90.0 - 40.0 * x),
            Some(50.0 + 25.0 * x),
            Some(49.0 + 25.0 * x),
            Some(48.0 + 25.0 * x),
            Some(10.0),
        ];
    }
    let svg = sweep_svg(&base).unwrap();
    assert!(
        svg.contains("falls (most loaded at the start)"),
        "kept, and said why"
    );
    assert!(svg.contains("r1") && svg.contains("r2"));
    assert!(
        !svg.contains("r3"),
        "the third place goes to the line of the start"
    );
    assert!(
        svg.contains(LOADING_CAPTION),
        "the caption says how the lines are chosen"
    );
    // When it is among the three of highest peak, nothing is added.
    for p in &mut base.points {
        p.loading_percent[0] = Some(200.0);
    }
    let svg = sweep_svg(&base).unwrap();
    assert!(!svg.contains("most loaded at the start") && svg.contains("r2"));
}

#[test]
fn sweep_csv_columns_are_element_dot_quantity() {
    let (code, out, _) = sweep_cli(&[&DCS3_SWEEP[..], &["--format", "csv"][..]].concat());
    assert_eq!(code, 0);
    let header = out.lines().next().unwrap();
    let grid = dcs3();
    for l in grid.lines() {
        assert!(
            header.contains(&format!(",{}.loading_percent,", l.id)),
            "{header}"
        );
    }
    assert!(!header.contains("loading_percent:"), "{header}");
    assert!(header.ends_with(",error"), "{header}");
    // The time series names the same quantity the same way.
    let ts = hvdcflow::timeseries::columns(&grid);
    assert!(ts.contains(&format!("{}.loading_percent", grid.lines()[0].id)));
}

/// The message of a failed `solve` (after `error: CASE: `).
fn solve_reason(case: &str, extra: &[&str]) -> String {
    let (code, _, err) = run_lossy(&[&["solve", case][..], extra].concat());
    assert_eq!(code, 3, "{err}");
    let line = err.lines().find(|l| l.starts_with("error: ")).unwrap();
    line.split_once(": ")
        .unwrap()
        .1
        .split_once(": ")
        .unwrap()
        .1
        .to_string()
}

#[test]
fn one_case_state_gives_one_reason_in_solve_sweep_and_timeseries() {
    use crate::common::cli::csv_cells;
    // Bb-B1 draws 300 GW: no state meets SPDC-1's limits.
    let text = dcs3_text().replacen("p_mw = -250.0", "p_mw = -300000", 1);
    let case = Temp::with("absurd.toml", &text);
    let reason = solve_reason(case.path(), &[]);
    assert!(reason.contains("SPDC-1"), "{reason}");
    // The sweep at the case's own target.
    let (code, out, _) = sweep_cli(&[
        case.path(),
        "--pfc",
        "SPDC-1",
        "--from",
        "0.5",
        "--to",
        "0.5",
        "--steps",
        "1",
        "--format",
        "csv",
    ]);
    assert_eq!(code, 3);
    assert_eq!(csv_cells(&out)[1].last().unwrap(), &reason, "sweep");
    // The time series of the shipped case with that load in the profile.
    let profile = Temp::with("absurd.csv", "step,Bb-B1.p_mw\n0,-300000\n");
    let (code, out, err) = run_lossy(&["timeseries", "data/cigre_dcs3.toml", profile.path()]);
    assert_eq!(code, 3);
    assert_eq!(csv_cells(&out)[1].last().unwrap(), &reason, "timeseries");
    assert!(err.contains(&reason), "{err}");
    // A state where Newton itself diverges (SPDC-1 fixed at n_H = 0): the message `solve` gives,
    // the set-points beyond the loadability and the bus where the voltage collapses, also in the
    // sweep.
    let reason = solve_reason(case.path(), &["--pfc", "SPDC-1=n_h:0"]);
    assert!(
        reason.contains("beyond the grid's loadability")
            && reason.contains("voltage collapse (bus \"Bb-B1\""),
        "{reason}"
    );
    let (code, out, _) = sweep_cli(&[
        case.path(),
        "--pfc",
        "SPDC-1",
        "--quantity",
        "n_h",
        "--from",
        "0",
        "--to",
        "0",
        "--steps",
        "1",
        "--format",
        "csv",
    ]);
    assert_eq!(code, 3);
    assert_eq!(csv_cells(&out)[1].last().unwrap(), &reason, "sweep");
    // ... and in the time series (SPDC-1 out of service in both).
    let off = Temp::with(
        "absurd-off.toml",
        text.replacen("mode = \"power\"", "in_service = false\nmode = \"power\"", 1),
    );
    let reason = solve_reason(off.path(), &[]);
    assert!(reason.contains("beyond the grid's loadability"), "{reason}");
    let profile = Temp::with(
        "absurd-off.csv",
        "step,Bb-B1.p_mw,SPDC-1.in_service\n0,-300000,0\n",
    );
    let (code, out, _) = run_lossy(&["timeseries", "data/cigre_dcs3.toml", profile.path()]);
    assert_eq!(code, 3);
    assert_eq!(csv_cells(&out)[1].last().unwrap(), &reason, "timeseries");
}
