//! Property tests (proptest): random valid grids and random mutations of the shipped cases.
//!
//! - Every random valid grid (islands, droop, shunts, PFCs blocked, fixed and in power mode; see
//!   `common/gen.rs`) solves, every reported number is finite, and `common::check_invariants`
//!   holds: Kirchhoff at every bus including PFC power, Σ injections = losses,
//!   `V_out = (1+n)V_in`, every set-point and power target met.
//! - Metamorphic relations on those grids: reordering buses, lines and PFCs; swapping line ends;
//!   rescaling both bases with every set-point kept in physical units; `circuits = 2` against two
//!   identical lines; `r_ohm_per_km × length_km` against `r_ohm`.
//! - Random mutations of `data/*.toml` and `tests/cases/*.toml` (records deleted or duplicated,
//!   numbers made extreme, strings changed, text truncated) never panic in the library, and on a
//!   successful solve every number is finite and the power balance holds. A smaller number of
//!   them go through the real binary: the exit status is 0–3, never a panic, and exit 0 prints one
//!   JSON document with every number finite.
//!
//! Case counts are bounded (256 per grid property, 1024 library mutations, 64 binary runs) so that
//! the file runs in a few seconds in a debug build. Failures are saved to
//! `proptest-regressions/properties.txt` and replayed first on the next run.
//!
//! Two properties failed on the solver when they were written, and their minimal inputs are plain
//! tests next to them: base rescaling with voltage factors of 0.5–2 (the flat start then ignored a
//! slack set-point far from 1 pu), and finite, balanced results of mutated cases that solve (exit 0
//! with inf, or with Σ injections far from the losses, on extreme inputs). Both pass since the
//! solver starts at the island's set-point, accepts only a round-off floor ≤ 1e-8 pu, and
//! validation bounds the bases and ratings.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use crate::common::cli::run;
use crate::common::gen::{build, grid_spec, to_toml, GridSpec};
use crate::common::temp::case_file;
use crate::common::{check_invariants, dcs3_text};
use hvdcflow::generate::SplitMix64;
use hvdcflow::{parse_case, Bases, BusKind, Grid, Line, PfcMode, PowerFlow, Resistance, SolveOptions};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;

/// Solves a grid that must solve, checks the invariants and that every number is finite.
fn solve_ok(grid: &Grid) -> PowerFlow {
    let pf = grid
        .solve(&SolveOptions::default())
        .unwrap_or_else(|e| panic!("sensible grid does not solve: {e}\ncase:\n{}", to_toml(grid)));
    assert_finite(&pf);
    check_invariants(grid, &pf);
    pf
}

/// Every number of a power flow.
fn numbers(pf: &PowerFlow) -> Vec<f64> {
    let mut v = vec![
        pf.max_mismatch_pu,
        pf.losses_pu,
        pf.losses_mw,
        pf.shunt_losses_pu,
        pf.shunt_losses_mw,
    ];
    v.extend(&pf.mismatch_history_pu);
    for b in &pf.buses {
        v.extend([b.v_pu, b.v_kv, b.p_pu, b.p_mw]);
    }
    for l in &pf.lines {
        v.extend([
            l.p_from_pu,
            l.p_to_pu,
            l.p_from_mw,
            l.p_to_mw,
            l.loss_pu,
            l.loss_mw,
            l.i_ka,
        ]);
        v.extend(l.loading_percent);
    }
    for p in &pf.pfcs {
        v.extend([p.n_h, p.dv_kv, p.p_pu, p.p_mw, p.converter_mw]);
        v.extend(p.p_target_pu);
        v.extend(p.p_line_pu);
    }
    v
}

fn assert_finite(pf: &PowerFlow) {
    for x in numbers(pf) {
        assert!(
            x.is_finite(),
            "non-finite number {x} in a solved power flow:\n{pf:#?}"
        );
    }
}

/// `|a − b| ≤ tol · (|a| + |b| + scale)`.
fn close(a: f64, b: f64, tol: f64, scale: f64) -> bool {
    (a - b).abs() <= tol * (a.abs() + b.abs() + scale)
}

/// The same results per id, to `tol` pu (powers, voltages, ratios) and `tol` relative for kA.
fn assert_same_by_id(a: &PowerFlow, b: &PowerFlow, tol: f64) {
    assert_eq!(a.buses.len(), b.buses.len());
    for x in &a.buses {
        let y = b.bus(&x.id).expect("same buses");
        assert!(
            (x.v_pu - y.v_pu).abs() <= tol,
            "bus {}: v {} vs {}",
            x.id,
            x.v_pu,
            y.v_pu
        );
        assert!(
            (x.p_pu - y.p_pu).abs() <= tol,
            "bus {}: p {} vs {}",
            x.id,
            x.p_pu,
            y.p_pu
        );
    }
    for x in &a.lines {
        let y = b.line(&x.id).expect("same lines");
        assert!((x.p_from_pu - y.p_from_pu).abs() <= tol, "line {}: p_from", x.id);
        assert!((x.p_to_pu - y.p_to_pu).abs() <= tol, "line {}: p_to", x.id);
        assert!(close(x.i_ka, y.i_ka, tol, 1.0), "line {}: i_ka", x.id);
    }
    for x in &a.pfcs {
        let y = b.pfc(&x.id).expect("same pfcs");
        assert!(
            (x.n_h - y.n_h).abs() <= tol,
            "pfc {}: n_h {} vs {}",
            x.id,
            x.n_h,
            y.n_h
        );
        assert!((x.p_pu - y.p_pu).abs() <= tol, "pfc {}: p", x.id);
    }
    assert!((a.losses_pu - b.losses_pu).abs() <= tol);
}

fn parts(g: &Grid) -> (String, Bases, Vec<hvdcflow::Bus>, Vec<Line>, Vec<hvdcflow::Pfc>) {
    let p = g.clone().into_parts();
    (p.name, p.bases, p.buses, p.lines, p.pfcs)
}

fn shuffle<T>(v: &mut [T], rng: &mut SplitMix64) {
    for k in (1..v.len()).rev() {
        v.swap(k, rng.below(k + 1));
    }
}

/// The line with its resistance in Ω per conductor and circuit (from `r_pu` on `bases`).
fn in_ohm(l: &Line, bases: &Bases) -> Line {
    let mut l = l.clone();
    if let Resistance::PerUnit { r_pu } = l.resistance {
        l.resistance = Resistance::Ohm {
            r_ohm: r_pu * bases.impedance_ohm() * f64::from(l.circuits) / bases.configuration.conductors(),
        };
    }
    l
}

/// Rescales both bases of the grid of `spec` by `fs` and `fv` with every set-point kept in
/// physical units, and compares the MW, kV and kA results.
fn rescaling(spec: &GridSpec, fs: f64, fv: f64) -> Result<(), TestCaseError> {
    let grid = build(spec);
    let (name, bases, buses, lines, pfcs) = parts(&grid);
    // The reference grid with every resistance in Ω, so that both grids hold the same physics.
    let lines: Vec<Line> = lines.iter().map(|l| in_ohm(l, &bases)).collect();
    let g1 = Grid::new(name.clone(), bases, buses.clone(), lines.clone(), pfcs.clone()).expect("valid");
    let a = solve_ok(&g1);
    let bases2 = Bases {
        power_mw: bases.power_mw * fs,
        voltage_kv: bases.voltage_kv * fv,
        ..bases
    };
    let buses2 = buses
        .iter()
        .map(|b| {
            let mut b = b.clone();
            b.kind = match b.kind {
                BusKind::Slack { v_pu } => BusKind::Slack { v_pu: v_pu / fv },
                BusKind::P { p_mw } => BusKind::P { p_mw },
                BusKind::Droop {
                    v_set_pu,
                    p_set_mw,
                    droop_pu,
                    ..
                } => BusKind::Droop {
                    deadband_pu: 0.0,
                    v_set_pu: v_set_pu / fv,
                    p_set_mw,
                    droop_pu: droop_pu * fs / fv,
                },
            };
            b
        })
        .collect();
    let g2 = Grid::new(name, bases2, buses2, lines, pfcs).expect("rescaled grid is valid");
    let b = solve_ok(&g2);
    let (s, v, i) = (
        bases.power_mw * fs.max(1.0),
        bases.voltage_kv * fv.max(1.0),
        bases.current_ka() * (fs / fv).max(1.0),
    );
    for (x, y) in a.buses.iter().zip(&b.buses) {
        prop_assert!(
            close(x.v_kv, y.v_kv, 1e-9, v),
            "bus {}: {} kV vs {} kV",
            x.id,
            x.v_kv,
            y.v_kv
        );
        prop_assert!(
            close(x.p_mw, y.p_mw, 1e-9, s),
            "bus {}: {} MW vs {} MW",
            x.id,
            x.p_mw,
            y.p_mw
        );
    }
    for (x, y) in a.lines.iter().zip(&b.lines) {
        prop_assert!(close(x.p_from_mw, y.p_from_mw, 1e-9, s), "line {}: p_from", x.id);
        prop_assert!(close(x.p_to_mw, y.p_to_mw, 1e-9, s), "line {}: p_to", x.id);
        prop_assert!(
            close(x.i_ka, y.i_ka, 1e-9, i),
            "line {}: i_ka {} vs {}",
            x.id,
            x.i_ka,
            y.i_ka
        );
    }
    for (x, y) in a.pfcs.iter().zip(&b.pfcs) {
        prop_assert!(
            (x.n_h - y.n_h).abs() <= 1e-9,
            "pfc {}: n_h {} vs {}",
            x.id,
            x.n_h,
            y.n_h
        );
        prop_assert!(close(x.p_mw, y.p_mw, 1e-9, s), "pfc {}: p", x.id);
        prop_assert!(close(x.dv_kv, y.dv_kv, 1e-9, v), "pfc {}: dv", x.id);
    }
    prop_assert!(close(a.losses_mw, b.losses_mw, 1e-9, s));
    Ok(())
}

/// Cases per property on generated grids.
const CASES: u32 = 256;

/// proptest's default configuration with the failures saved to
/// `proptest-regressions/properties.txt` (relative to the crate root, where `cargo test` runs).
fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "proptest-regressions/properties.txt",
        ))),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, max_shrink_iters: 2000, ..config() })]

    /// (a, c) Random valid grids solve; the solution is finite and satisfies every invariant.
    #[test]
    fn valid_grids_solve_and_satisfy_invariants(spec in grid_spec()) {
        let grid = build(&spec);
        solve_ok(&grid);
    }

    /// Reordering buses, lines and PFCs gives the same results per id.
    #[test]
    fn reordering_gives_the_same_results(spec in grid_spec(), seed in any::<u64>()) {
        let grid = build(&spec);
        let a = solve_ok(&grid);
        let (name, bases, mut buses, mut lines, mut pfcs) = parts(&grid);
        let mut rng = SplitMix64::new(seed);
        shuffle(&mut buses, &mut rng);
        shuffle(&mut lines, &mut rng);
        shuffle(&mut pfcs, &mut rng);
        let shuffled = Grid::new(name, bases, buses, lines, pfcs).expect("reordered grid is valid");
        let b = solve_ok(&shuffled);
        assert_same_by_id(&a, &b, 1e-9);
    }

    /// Swapping a line's ends swaps p_from and p_to and negates i_ka; nothing else changes.
    #[test]
    fn swapped_line_ends(spec in grid_spec(), mask in any::<u64>()) {
        let grid = build(&spec);
        let a = solve_ok(&grid);
        let (name, bases, buses, mut lines, pfcs) = parts(&grid);
        let swapped: Vec<bool> = (0..lines.len()).map(|k| mask >> (k % 64) & 1 == 1 || k == 0).collect();
        for (l, &s) in lines.iter_mut().zip(&swapped) {
            if s {
                std::mem::swap(&mut l.from, &mut l.to);
            }
        }
        let g2 = Grid::new(name, bases, buses, lines, pfcs).expect("swapped grid is valid");
        let b = solve_ok(&g2);
        for (x, y) in a.buses.iter().zip(&b.buses) {
            prop_assert!((x.v_pu - y.v_pu).abs() <= 1e-9, "bus {}", x.id);
            prop_assert!((x.p_pu - y.p_pu).abs() <= 1e-9, "bus {}", x.id);
        }
        for ((x, y), &s) in a.lines.iter().zip(&b.lines).zip(&swapped) {
            let (pf, pt, i) = if s { (y.p_to_pu, y.p_from_pu, -y.i_ka) } else { (y.p_from_pu, y.p_to_pu, y.i_ka) };
            prop_assert!((x.p_from_pu - pf).abs() <= 1e-9, "line {}: p_from {} vs {}", x.id, x.p_from_pu, pf);
            prop_assert!((x.p_to_pu - pt).abs() <= 1e-9, "line {}: p_to {} vs {}", x.id, x.p_to_pu, pt);
            prop_assert!(close(x.i_ka, i, 1e-9, 1.0), "line {}: i_ka {} vs {}", x.id, x.i_ka, i);
            prop_assert!((x.loss_pu - y.loss_pu).abs() <= 1e-9, "line {}: loss", x.id);
        }
        for (x, y) in a.pfcs.iter().zip(&b.pfcs) {
            prop_assert!((x.n_h - y.n_h).abs() <= 1e-9, "pfc {}", x.id);
        }
    }

    /// Rescaling S_base and V_base with every set-point kept in physical units (MW, kV, Ω, µS)
    /// gives the same MW, kV and kA. Slack and droop voltages are pu, so they change by 1/f_V, and
    /// the droop constant (pu on pu) by f_S/f_V.
    #[test]
    fn base_rescaling_keeps_physical_results(spec in grid_spec(), fs in 0.1..10.0f64, fv in 0.5..2.0f64) {
        rescaling(&spec, fs, fv)?;
    }

    /// The same relation with the voltage base changed by at most 3 %, so that every slack and
    /// droop set-point stays within 0.92–1.09 pu, and any power base.
    #[test]
    fn base_rescaling_near_unit_voltage(spec in grid_spec(), fs in 0.1..10.0f64, fv in 0.97..1.03f64) {
        rescaling(&spec, fs, fv)?;
    }

    /// A line with `circuits = 2` and two identical parallel lines with `circuits = 1` give the
    /// same bus voltages and injections, and the pair carries what the double line carries.
    #[test]
    fn two_circuits_equal_two_lines(spec in grid_spec(), which in 0.0..1.0f64) {
        let grid = build(&spec);
        let (name, bases, buses, lines, pfcs) = parts(&grid);
        let controlled: Vec<&str> = pfcs
            .iter()
            .filter(|p| matches!(p.mode, PfcMode::Power { .. }))
            .filter_map(|p| p.control.as_ref().map(|c| c.line.as_str()))
            .collect();
        let free: Vec<usize> = (0..lines.len()).filter(|&k| !controlled.contains(&lines[k].id.as_str())).collect();
        prop_assume!(!free.is_empty());
        let k = free[((which * free.len() as f64) as usize).min(free.len() - 1)];
        let mut lines: Vec<Line> = lines.iter().map(|l| in_ohm(l, &bases)).collect();
        lines[k].circuits = 2;
        let double = Grid::new(name.clone(), bases, buses.clone(), lines.clone(), pfcs.clone()).expect("valid");
        let mut one = lines[k].clone();
        one.circuits = 1;
        let mut twin = one.clone();
        twin.id = format!("{}-twin", one.id);
        lines[k] = one;
        lines.push(twin);
        let pair = Grid::new(name, bases, buses, lines, pfcs).expect("valid");
        let a = solve_ok(&double);
        let b = solve_ok(&pair);
        for (x, y) in a.buses.iter().zip(&b.buses) {
            prop_assert!((x.v_pu - y.v_pu).abs() <= 1e-9, "bus {}: {} vs {}", x.id, x.v_pu, y.v_pu);
            prop_assert!((x.p_pu - y.p_pu).abs() <= 1e-9, "bus {}", x.id);
        }
        let (x, y1, y2) = (&a.lines[k], &b.lines[k], b.lines.last().unwrap());
        prop_assert!((x.p_from_pu - (y1.p_from_pu + y2.p_from_pu)).abs() <= 1e-9);
        prop_assert!((x.p_to_pu - (y1.p_to_pu + y2.p_to_pu)).abs() <= 1e-9);
        // i_ka is per circuit.
        prop_assert!(close(x.i_ka, y1.i_ka, 1e-9, 1.0) && close(x.i_ka, y2.i_ka, 1e-9, 1.0));
        prop_assert!((a.losses_pu - b.losses_pu).abs() <= 1e-9);
    }

    /// `r_ohm_per_km` with `length_km` gives the same results as `r_ohm` = their product.
    #[test]
    fn per_km_equals_ohm(spec in grid_spec()) {
        let grid = build(&spec);
        let (name, bases, buses, lines, pfcs) = parts(&grid);
        let mut changed = 0;
        let lines2: Vec<Line> = lines
            .iter()
            .map(|l| {
                let mut l = l.clone();
                if let (Resistance::PerKm { r_ohm_per_km }, Some(len)) = (l.resistance, l.length_km) {
                    l.resistance = Resistance::Ohm { r_ohm: r_ohm_per_km * len };
                    changed += 1;
                }
                l
            })
            .collect();
        prop_assume!(changed > 0);
        let a = solve_ok(&grid);
        let g2 = Grid::new(name, bases, buses, lines2, pfcs).expect("valid");
        let b = solve_ok(&g2);
        assert_same_by_id(&a, &b, 1e-9);
    }
}

// ---------------------------------------------------------------------------------------------
// Mutations of the shipped case files.

/// The text of every case in `data/` and `tests/cases/` (the invalid ones included).
fn seed_cases() -> Vec<String> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for dir in ["data", "tests/cases", "tests/cases/invalid"] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(root.join(dir))
            .expect("case directory")
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        for f in files {
            out.push(std::fs::read_to_string(f).expect("case text"));
        }
    }
    assert!(out.len() >= 9, "seed cases found: {}", out.len());
    out
}

const EXTREMES: &[&str] = &[
    "0",
    "0.0",
    "-1",
    "-1.0",
    "1e-308",
    "-1e-308",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "5e-324",
    "1e-14",
    "1e15",
    "2",
    "1000000",
    "-0.0",
    "4294967296",
    "\"x\"",
    "true",
];

const STRINGS: &[&str] = &[
    "",
    "X",
    "Bb-A1",
    "Bb-B4s",
    "A",
    "Cs",
    "slack",
    "p",
    "droop",
    "power",
    "fixed",
    "blocked",
    "cable",
    "bipolar",
    "asymmetric_monopole",
    "é\u{0}ü",
    "SPDC-1",
    "B1-B4s",
];

/// One mutation, chosen by `kind`, at positions chosen by `a` and `b` (fractions).
#[derive(Debug, Clone)]
struct Mutation {
    kind: u8,
    a: f64,
    b: usize,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    (0u8..7, 0.0..1.0f64, any::<usize>()).prop_map(|(kind, a, b)| Mutation { kind, a, b })
}

fn at(frac: f64, n: usize) -> usize {
    ((frac * n as f64) as usize).min(n.saturating_sub(1))
}

/// Start offsets of the `[[...]]` records of a case text, and the text length at the end.
fn records(text: &str) -> Vec<usize> {
    let mut starts: Vec<usize> = text.match_indices("\n[[").map(|(k, _)| k + 1).collect();
    starts.push(text.len());
    starts
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.lines().collect();
    match m.kind {
        // Delete or duplicate a record.
        0 | 1 => {
            let r = records(text);
            if r.len() < 2 {
                return text.to_string();
            }
            let k = at(m.a, r.len() - 1);
            let rec = &text[r[k]..r[k + 1]];
            if m.kind == 0 {
                format!("{}{}", &text[..r[k]], &text[r[k + 1]..])
            } else {
                format!("{}{rec}\n{}", &text[..r[k + 1]], &text[r[k + 1]..])
            }
        }
        // A value becomes an extreme number (or a wrong type).
        2 | 3 => {
            let values: Vec<usize> = (0..lines.len()).filter(|&k| lines[k].contains(" = ")).collect();
            if values.is_empty() {
                return text.to_string();
            }
            let k = values[at(m.a, values.len())];
            let key = lines[k].split(" = ").next().unwrap_or("");
            let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            out[k] = format!("{key} = {}", EXTREMES[m.b % EXTREMES.len()]);
            out.join("\n")
        }
        // A string value changes.
        4 => {
            let values: Vec<usize> = (0..lines.len()).filter(|&k| lines[k].contains(" = \"")).collect();
            if values.is_empty() {
                return text.to_string();
            }
            let k = values[at(m.a, values.len())];
            let key = lines[k].split(" = ").next().unwrap_or("");
            let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            out[k] = format!("{key} = {:?}", STRINGS[m.b % STRINGS.len()]);
            out.join("\n")
        }
        // Delete one line of text.
        5 => {
            let k = at(m.a, lines.len());
            let mut out: Vec<&str> = lines.clone();
            if !out.is_empty() {
                out.remove(k);
            }
            out.join("\n")
        }
        // Truncate.
        _ => {
            let mut cut = at(m.a, text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text[..cut].to_string()
        }
    }
}

/// The mutated case of `seed` (an index into the seed cases) after `muts`.
fn mutated(cases: &[String], seed: usize, muts: &[Mutation]) -> String {
    let mut text = cases[seed % cases.len()].clone();
    for m in muts {
        text = apply(&text, m);
    }
    text
}

/// Parses and solves, catching panics (a panic fails the test, naming the case); formats every
/// error, so that its message cannot panic either. Returns the power flow of a successful solve.
fn library_run(text: &str) -> Option<PowerFlow> {
    let result = catch_unwind(AssertUnwindSafe(|| match parse_case(text, "mutated.toml") {
        Err(e) => {
            assert!(!e.to_string().is_empty());
            None
        }
        Ok(grid) => match grid.solve(&SolveOptions::default()) {
            Err(e) => {
                assert!(!e.to_string().is_empty());
                None
            }
            Ok(pf) => Some(pf),
        },
    }));
    match result {
        Ok(s) => s,
        Err(_) => panic!("panic on the case:\n{text}"),
    }
}

/// On a successful solve every number is finite and the power balance holds relative to the size
/// of the powers.
fn assert_solved_sensibly(pf: &PowerFlow, text: &str) {
    for x in numbers(pf) {
        assert!(
            x.is_finite(),
            "solved with a non-finite number {x}; case:\n{text}"
        );
    }
    let scale: f64 = 1.0 + pf.buses.iter().map(|b| b.p_pu.abs()).sum::<f64>();
    let total = pf.total_injection_pu();
    assert!(
        (total - pf.losses_pu).abs() <= 1e-6 * scale,
        "solved, but Σ injections {total} != losses {}; case:\n{text}",
        pf.losses_pu
    );
}

/// JSON fields that must be numbers (a NaN or infinity would be printed as null).
const NUMERIC: &[(&str, &[&str])] = &[
    ("buses", &["v_pu", "v_kv", "p_pu", "p_mw"]),
    (
        "lines",
        &[
            "p_from_pu",
            "p_to_pu",
            "p_from_mw",
            "p_to_mw",
            "loss_pu",
            "loss_mw",
            "i_ka",
        ],
    ),
    ("pfcs", &["n_h", "dv_kv", "p_pu", "p_mw", "converter_mw"]),
];

fn binary_run(text: &str, k: u64) {
    let case = case_file(&format!("prop-{k}-{:x}", text.len()), text);
    let out = run(&["solve", case.path(), "--format", "json"]);
    drop(case);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let code = out.status.code();
    assert!(
        matches!(code, Some(0..=3)),
        "exit status {code:?}; stderr:\n{stderr}\ncase:\n{text}"
    );
    assert!(!stderr.contains("panicked"), "panic:\n{stderr}\ncase:\n{text}");
    if code == Some(0) {
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("exit 0 without one JSON document ({e}); case:\n{text}"));
        for key in [
            "max_mismatch_pu",
            "losses_pu",
            "losses_mw",
            "shunt_losses_pu",
            "shunt_losses_mw",
        ] {
            assert!(
                doc[key].is_f64() || doc[key].is_i64() || doc[key].is_u64(),
                "{key} is {}; case:\n{text}",
                doc[key]
            );
        }
        for (array, fields) in NUMERIC {
            for el in doc[*array].as_array().expect("array") {
                for f in *fields {
                    assert!(
                        el[*f].is_number(),
                        "{array}.{f} = {} on exit 0; case:\n{text}",
                        el[*f]
                    );
                }
            }
        }
        for x in doc["mismatch_history_pu"].as_array().expect("history") {
            assert!(x.is_number(), "mismatch history holds {x}; case:\n{text}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, ..config() })]

    /// Mutated cases never panic in the library: the result is a power flow or a typed error.
    #[test]
    fn mutated_cases_never_panic(seed in any::<usize>(), muts in proptest::collection::vec(mutation(), 1..=3)) {
        let cases = seed_cases();
        let text = mutated(&cases, seed, &muts);
        library_run(&text);
    }

    /// Mutated cases that solve give finite numbers and a balanced power flow.
    #[test]
    fn mutated_cases_that_solve_are_finite_and_balanced(seed in any::<usize>(), muts in proptest::collection::vec(mutation(), 1..=3)) {
        let cases = seed_cases();
        let text = mutated(&cases, seed, &muts);
        if let Some(pf) = library_run(&text) {
            assert_solved_sensibly(&pf, &text);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..config() })]

    /// Mutated cases through the real binary: exit 0–3, no panic, exit 0 prints finite JSON.
    #[test]
    fn mutated_cases_through_the_binary(seed in any::<usize>(), muts in proptest::collection::vec(mutation(), 1..=3), k in any::<u64>()) {
        let cases = seed_cases();
        let text = mutated(&cases, seed, &muts);
        binary_run(&text, k);
    }
}

/// The checks can fail: a power flow checked against a grid whose set-points were all changed after
/// the solve fails `check_invariants`, and differs from that grid's own power flow.
#[test]
fn the_invariant_check_can_fail() {
    let spec: GridSpec = {
        use proptest::strategy::ValueTree;
        let mut runner = proptest::test_runner::TestRunner::deterministic();
        grid_spec().new_tree(&mut runner).unwrap().current()
    };
    let grid = build(&spec);
    let pf = solve_ok(&grid);
    // Claim every bus has another set-point than the grid was solved with.
    let (name, bases, mut buses, lines, pfcs) = parts(&grid);
    for b in &mut buses {
        match &mut b.kind {
            BusKind::Slack { v_pu } => *v_pu += 0.01,
            BusKind::P { p_mw } => *p_mw += 1.0,
            BusKind::Droop { p_set_mw, .. } => *p_set_mw += 1.0,
        }
    }
    let lied = Grid::new(name, bases, buses, lines, pfcs).unwrap();
    let r = catch_unwind(AssertUnwindSafe(|| check_invariants(&lied, &pf)));
    assert!(
        r.is_err(),
        "check_invariants accepted a power flow of another grid"
    );
    // And the comparison of the metamorphic relations tells the two grids apart.
    let other = solve_ok(&lied);
    let r = catch_unwind(AssertUnwindSafe(|| assert_same_by_id(&pf, &other, 1e-9)));
    assert!(
        r.is_err(),
        "assert_same_by_id accepted the power flows of two different grids"
    );
}

// ---------------------------------------------------------------------------------------------
// The minimal inputs of the failures found by `mutated_cases_that_solve_are_finite_and_balanced`:
// data/cigre_dcs3.toml with one value changed. Each used to exit 0 with a
// non-finite number or an unbalanced power flow; now each is rejected or solved exactly.

/// `data/cigre_dcs3.toml` with the first occurrence of `from` replaced by `to`.
fn dcs3_with(from: &str, to: &str) -> String {
    let text = dcs3_text();
    assert!(text.contains(from), "{from:?} not in the case");
    text.replacen(from, to, 1)
}

#[test]
fn solved_tiny_rating_is_finite() {
    let text = dcs3_with("rated_current_ka = 2.265", "rated_current_ka = 1e-308");
    if let Some(pf) = library_run(&text) {
        assert_solved_sensibly(&pf, &text);
    }
}

#[test]
fn solved_tiny_length_is_balanced() {
    let text = dcs3_with("length_km = 200.0", "length_km = 1e-14");
    if let Some(pf) = library_run(&text) {
        assert_solved_sensibly(&pf, &text);
    }
}

#[test]
fn solved_huge_voltage_base_is_balanced() {
    let text = dcs3_with("base_voltage_kv = 800.0", "base_voltage_kv = 1e15");
    if let Some(pf) = library_run(&text) {
        assert_solved_sensibly(&pf, &text);
    }
}

/// The minimal input of `base_rescaling_keeps_physical_results`: a loop of three buses without
/// loads, the slack at 1.3 pu, and a power-mode PFC at the slack holding 0 on the loop's line. The
/// solution is trivial (every voltage 1.3 pu, n_H = 0); the bases do not matter.
#[test]
fn slack_at_1_3_pu_with_a_pfc_at_the_slack_solves() {
    let text = r#"
[grid]
base_power_mw = 10.0
base_voltage_kv = 50.0
configuration = "bipolar"

[[bus]]
id = "S"
type = "slack"
v_pu = 1.3

[[bus]]
id = "B"
type = "p"
p_mw = 0.0

[[bus]]
id = "Ss"
type = "p"
p_mw = 0.0

[[line]]
id = "S-B"
from = "S"
to = "B"
r_ohm = 0.4

[[line]]
id = "B-Ss"
from = "B"
to = "Ss"
r_ohm = 0.05

[[pfc]]
id = "P"
input = "S"
output = "Ss"
mode = "power"
line = "B-Ss"
at = "Ss"
p_target_mw = 0.0
"#;
    let grid = parse_case(text, "loop.toml").expect("valid case");
    let pf = solve_ok(&grid);
    assert!(pf.pfc("P").unwrap().n_h.abs() < 1e-12);
}

/// DCS3 with SPDC-1's target and limits set (`rating_mw` when given).
fn dcs3_limited(target_pu: f64, n_min: f64, n_max: f64, rating_mw: Option<f64>) -> Grid {
    let grid = parse_case(&dcs3_text(), "dcs3.toml").expect("shipped case");
    grid.edit(|g| {
        let p = &mut g.pfcs[0];
        p.mode = PfcMode::Power {
            p_target_mw: target_pu * 500.0,
        };
        p.n_h_min = Some(n_min);
        p.n_h_max = n_max;
        p.rating_mw = rating_mw;
    })
    .expect("valid limits")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, max_shrink_iters: 200, ..config() })]

    /// Issue 12: holding at a limit gives the same state with the dense and the sparse solver and
    /// in any element order, and the held state meets every limit of the converter.
    #[test]
    fn holding_at_a_limit_is_the_same_with_every_solver_and_order(
        target_pu in -0.6f64..1.5,
        n_min in -0.05f64..-0.0005,
        n_max in 0.0005f64..0.05,
        rating in proptest::option::of(0.05f64..5.0),
        seed in any::<u64>(),
    ) {
        let grid = dcs3_limited(target_pu, n_min, n_max, rating);
        let opts = |solver| SolveOptions { tolerance_pu: 1e-12, solver, ..SolveOptions::default() };
        let dense = grid.solve(&opts(hvdcflow::SolverKind::Dense));
        let sparse = grid.solve(&opts(hvdcflow::SolverKind::Sparse));
        let mut parts = grid.clone().into_parts();
        let mut rng = SplitMix64::new(seed);
        shuffle(&mut parts.buses, &mut rng);
        shuffle(&mut parts.lines, &mut rng);
        let reordered = Grid::from_parts(parts).expect("reordered grid is valid").solve(&opts(hvdcflow::SolverKind::Auto));
        prop_assert_eq!(dense.is_ok(), sparse.is_ok(), "dense {:?} sparse {:?}", dense.as_ref().err(), sparse.as_ref().err());
        prop_assert_eq!(dense.is_ok(), reordered.is_ok());
        if let (Ok(d), Ok(s), Ok(r)) = (dense, sparse, reordered) {
            let (pd, ps, pr) = (&d.pfcs[0], &s.pfcs[0], r.pfc("SPDC-1").unwrap());
            for (x, name) in [(ps, "sparse"), (pr, "reordered")] {
                prop_assert!((pd.n_h - x.n_h).abs() < 1e-9, "{name}: n_h {} vs {}", pd.n_h, x.n_h);
                prop_assert!((pd.p_line_pu.unwrap() - x.p_line_pu.unwrap()).abs() < 1e-8, "{name}");
                prop_assert_eq!(pd.at_limit, x.at_limit, "{}", name);
            }
            prop_assert!(pd.n_h >= n_min - 1e-12 && pd.n_h <= n_max + 1e-12, "n_h {} outside {n_min}..{n_max}", pd.n_h);
            if let Some(r) = rating {
                prop_assert!(pd.converter_mw <= r * (1.0 + 1e-8), "converter {} above {r}", pd.converter_mw);
            }
            prop_assert_eq!(pd.target_met == Some(false), pd.at_limit.is_some());
            prop_assert!(d.buses.iter().all(|b| b.v_pu > 0.5), "voltages {:?}", d.buses.iter().map(|b| b.v_pu).collect::<Vec<_>>());
            check_invariants(&grid, &d);
        }
    }
}
