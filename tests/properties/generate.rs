//! Generated overlay grids (`hvdcflow::generate`): valid, deterministic, sparse, solvable within
//! line ratings and voltage limits with every invariant of `common::check_invariants`; and case
//! files written by `to_toml` read back to the same grid.

use crate::common::*;
use hvdcflow::generate::{generate, GenerateError, GenerateOptions, MAX_GENERATED_BUSES};
use hvdcflow::{load_case, parse_case, to_toml, Grid, LineKind, PfcMode};

fn gen(n: usize, seed: u64, pfcs: usize) -> Grid {
    generate(&GenerateOptions::new(n, seed).with_pfcs(pfcs))
        .unwrap_or_else(|e| panic!("n={n} seed={seed} pfcs={pfcs}: {e}"))
}

fn mean_degree(g: &Grid) -> f64 {
    2.0 * g.lines().len() as f64 / g.buses().len() as f64
}

/// Solves with the invariants checked; returns (max loading %, min V pu, max V pu, max |n_H|).
fn solve_and_measure(g: &Grid) -> (f64, f64, f64, f64) {
    let pf = solve_checked(g);
    assert!(pf.iterations <= 8, "{}: {:?}", g.name(), pf.mismatch_history_pu);
    let load = pf
        .lines
        .iter()
        .map(|l| l.loading_percent.expect("generated lines are rated"))
        .fold(0.0, f64::max);
    let vmin = pf.buses.iter().map(|b| b.v_pu).fold(f64::INFINITY, f64::min);
    let vmax = pf.buses.iter().map(|b| b.v_pu).fold(0.0, f64::max);
    let nh = pf.pfcs.iter().map(|p| p.n_h.abs()).fold(0.0, f64::max);
    (load, vmin, vmax, nh)
}

fn roundtrip(g: &Grid) {
    let text = to_toml(g);
    let back = parse_case(&text, "written.toml").unwrap_or_else(|e| panic!("{}: {e}\n{text}", g.name()));
    assert_eq!(&back, g, "{}", g.name());
    assert_eq!(to_toml(&back), text);
}

#[test]
fn bad_arguments_are_typed_errors() {
    for n in [0, 1, MAX_GENERATED_BUSES + 1, usize::MAX] {
        assert!(matches!(
            generate(&GenerateOptions::new(n, 1)),
            Err(GenerateError::BusCount { buses, .. }) if buses == n
        ));
    }
    // Two buses: the one line is a spanning tree, so no PFC can be placed.
    for seed in 0..5 {
        let e = generate(&GenerateOptions::new(2, seed).with_pfcs(1)).unwrap_err();
        assert!(
            matches!(e, GenerateError::TooManyPfcs { requested: 1, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("cannot place 1 PFCs"));
    }
    let e = generate(&GenerateOptions::new(50, 1).with_pfcs(usize::MAX)).unwrap_err();
    assert!(matches!(e, GenerateError::TooManyPfcs { .. }));
}

#[test]
fn deterministic_per_seed() {
    let a = to_toml(&gen(300, 42, 6));
    assert_eq!(a, to_toml(&gen(300, 42, 6)));
    assert_ne!(a, to_toml(&gen(300, 43, 6)));
    assert_ne!(to_toml(&gen(300, 42, 0)), to_toml(&gen(300, 43, 0)));
}

#[test]
fn structure_of_generated_grids() {
    for (n, k) in [(50, 1), (200, 4), (1000, 20), (10_000, 20)] {
        let g = gen(n, 3, k);
        assert_eq!(g.buses().len(), n + k);
        assert_eq!(g.pfcs().len(), k);
        let d = mean_degree(&gen(n, 3, 0));
        assert!((2.5..4.0).contains(&d), "n={n}: mean degree {d}");
        let kinds = |kind| g.lines().iter().filter(|l| l.kind == Some(kind)).count();
        assert!(kinds(LineKind::Cable) > 0 && kinds(LineKind::Overhead) > kinds(LineKind::Cable));
        let slacks = g.buses().iter().filter(|b| b.kind.keyword() == "slack").count();
        let droops = g.buses().iter().filter(|b| b.kind.keyword() == "droop").count();
        assert_eq!(slacks, 1);
        assert_eq!(droops, (n / 100).max(1));
        let mean_len = g.lines().iter().map(|l| l.length_km.unwrap()).sum::<f64>() / g.lines().len() as f64;
        assert!(
            (80.0..250.0).contains(&mean_len),
            "n={n}: mean length {mean_len} km"
        );
        assert!(g.lines().iter().all(|l| l.length_km.unwrap() >= 10.0));
        assert!(g
            .pfcs()
            .iter()
            .all(|p| matches!(p.mode, PfcMode::Power { .. })
                && p.output.starts_with(&format!("{}-s", p.input))));
    }
}

#[test]
fn generated_grids_solve_within_ratings() {
    for n in [8, 50, 200, 1000] {
        for k in [0, n / 50] {
            let g = gen(n, 1, k);
            let (load, vmin, vmax, nh) = solve_and_measure(&g);
            println!(
                "n={n} pfcs={k}: max loading {load:.1} %, V {vmin:.4}..{vmax:.4} pu, max |n_H| {nh:.2e}"
            );
            assert!(load < 100.0, "n={n}: loading {load} %");
            assert!(vmin > 0.9 && vmax < 1.1, "n={n}: V {vmin}..{vmax}");
            assert!(nh < 0.05, "n={n}: n_H {nh}");
        }
    }
}

#[test]
fn many_small_grids_solve() {
    for seed in 0..25 {
        for n in [2, 3, 4, 6, 12, 30, 60] {
            let k = if n >= 12 { 2 } else { 0 };
            let g = gen(n, seed, k);
            let (load, vmin, vmax, _) = solve_and_measure(&g);
            assert!(load < 100.0 && vmin > 0.9 && vmax < 1.1, "n={n} seed={seed}");
        }
    }
}

/// Regression: with PFCs on any non-bridge lines, two of them could together cut off a part of the
/// grid without a slack or droop bus (seed 15 did at 300 buses); lines outside a spanning tree cannot.
#[test]
fn pfc_lines_never_cut_off_a_part() {
    for seed in 0..60 {
        gen(300, seed, 6);
        gen(100, seed, 5);
    }
    solve_and_measure(&gen(300, 15, 6));
}

#[test]
fn written_case_files_read_back_equal() {
    let mut grids = vec![dcs3(), dcs3_shunt()];
    for ov in ["SPDC-1=blocked", "SPDC-1=n_h:0.002", "SPDC-1=p_mw:150"] {
        grids.push(with(&dcs3(), ov));
    }
    for e in std::fs::read_dir(path("tests/cases")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            if let Ok(g) = load_case(&p) {
                grids.push(g);
            }
        }
    }
    grids.extend([gen(2, 0, 0), gen(40, 9, 2), gen(500, 5, 10)]);
    for g in &grids {
        roundtrip(g);
    }
    // Awkward ids and name survive the escaping (control characters in ids are rejected).
    let hvdcflow::GridParts {
        bases,
        mut buses,
        mut lines,
        mut pfcs,
        ..
    } = dcs3().into_parts();
    let weird = "B\"4\\s é";
    let old = "Bb-B4s";
    buses
        .iter_mut()
        .filter(|b| b.id == old)
        .for_each(|b| b.id = weird.into());
    lines
        .iter_mut()
        .filter(|l| l.to == old)
        .for_each(|l| l.to = weird.into());
    for p in &mut pfcs {
        p.output = weird.into();
        p.control.as_mut().unwrap().at = weird.into();
    }
    let g = Grid::new("quote \" and\nnewline", bases, buses, lines, pfcs).unwrap();
    roundtrip(&g);
}

#[test]
fn ten_thousand_buses_generate() {
    let g = gen(10_000, 11, 5);
    assert_eq!(g.buses().len(), 10_005);
}

/// CPU time of this thread in seconds, where Linux reports it (wall time misleads on a busy machine).
fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

/// 100 000 buses: under a second in release, about ten in a debug build, hence ignored; run with
/// `cargo test --release --test generate -- --ignored --nocapture` for the timings.
#[test]
#[ignore]
fn generation_time_up_to_100_000_buses() {
    for n in [1_000, 10_000, 100_000] {
        for k in [0, 10] {
            let (t, cpu) = (std::time::Instant::now(), thread_cpu_s());
            let g = gen(n, 1, k);
            let dt = t.elapsed();
            let cpu = thread_cpu_s()
                .zip(cpu)
                .map(|(b, a)| format!(", CPU {:.3} s", b - a));
            println!(
                "n={n} pfcs={k}: wall {dt:.3?}{}, mean degree {:.3}",
                cpu.unwrap_or_default(),
                mean_degree(&g)
            );
            assert_eq!(g.buses().len(), n + k);
        }
    }
}
