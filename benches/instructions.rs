//! Instruction counts of the solves the README quotes, measured with valgrind's callgrind, so that
//! a regression shows as a count and not as a median inside the shared machine's noise.
//!
//! `cargo bench --bench instructions [FILTER]` runs every workload (or those whose name contains
//! FILTER) as a child process of this same binary under `valgrind --tool=callgrind`, twice: with
//! 0 and with N repetitions after one warm-up repetition. It prints `(count(N) − count(0)) / N`,
//! the instructions of one repetition with the setup (parsing, generation, preparation, the
//! warm-up) taken out. Counts are exact and repeat to within a few instructions; they change only
//! with the code, the compiler or the dependencies. Without valgrind the bench says so and
//! exits 0 (`apt install valgrind` provides it).
//!
//! The workloads:
//! - `dcs3_prepared`: CIGRE DCS3 (8 buses, SPDC-1 in power mode) re-solved in a prepared problem
//!   and workspace, what a time series or secondary controller repeats;
//! - `dcs3_one_shot`: the same case from the validated grid to the report in engineering units
//!   (network, pattern, symbolic analysis, Newton, post-processing);
//! - `meshed_200_prepared`, `meshed_200_4_pfcs_prepared`, `meshed_200_4_pfcs_one_shot`: a
//!   generated 200-bus grid (`generate 200 --seed 1`), without and with 4 PFCs;
//! - `meshed_10000_prepared`, `meshed_10000_200_pfcs_prepared`: 10,000 buses, without and with
//!   200 PFCs (sparse path);
//! - `*_one_shot_solve`: the validated grid to the solved state without the report (network,
//!   problem with its pattern, workspace with its symbolic analysis, Newton), to set against the
//!   prepared solve of the same grid.
//! - `read_2000_toml`: the 2,000-bus generated grid's TOML case text (as `to_toml` writes it, the
//!   fast one-pass path) parsed and validated into a grid, what `hvdcflow solve` does first.
//! - `n_minus_1_200`: the N-1 screen of every line of the 200-bus grid, on one thread.

use std::hint::black_box;
use std::path::Path;
use std::process::Command;

use hvdcflow::studies::{contingency, ContingencyOptions};
use hvdcflow::{
    generate, parse_case, to_toml, GenerateOptions, Grid, Network, Problem, SolveOptions, SolverKind,
};

/// The variable that makes this binary run one workload (`NAME:REPETITIONS`) instead of the
/// driver.
const WORKLOAD: &str = "HVDCFLOW_INSTRUCTIONS_WORKLOAD";

/// The workloads and their repetitions (enough for the count per repetition to be exact to well
/// under 0.1 %).
const WORKLOADS: [(&str, usize); 13] = [
    ("dcs3_prepared", 200),
    ("dcs3_one_shot", 100),
    ("meshed_200_prepared", 50),
    ("meshed_200_one_shot_solve", 20),
    ("meshed_200_4_pfcs_one_shot_solve", 20),
    ("meshed_200_4_pfcs_prepared", 50),
    ("meshed_200_4_pfcs_one_shot", 20),
    ("meshed_10000_prepared", 4),
    ("meshed_10000_200_pfcs_prepared", 4),
    ("meshed_10000_one_shot_solve", 2),
    ("meshed_10000_200_pfcs_one_shot_solve", 2),
    ("read_2000_toml", 4),
    ("n_minus_1_200", 1),
];

fn main() {
    if let Ok(spec) = std::env::var(WORKLOAD) {
        let (name, reps) = spec.split_once(':').expect("NAME:REPETITIONS");
        run(name, reps.parse().expect("a number of repetitions"));
        return;
    }
    // `cargo bench` passes `--bench`; any other argument filters the workloads.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    if Command::new("valgrind").arg("--version").output().is_err() {
        println!("instructions: valgrind is not installed; no instruction counts (apt install valgrind)");
        return;
    }
    let exe = std::env::current_exe().expect("the bench binary's path");
    let dir = std::env::temp_dir().join(format!("hvdcflow-callgrind-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    println!("{:<34} {:>16}  {:>5}", "workload", "instructions", "reps");
    // A filter that names a workload outside the list runs it (a few repetitions).
    let extra = filter
        .as_deref()
        .filter(|f| parse_meshed(f).is_some() && !WORKLOADS.iter().any(|(n, _)| n == f))
        .map(|f| (f.to_string(), 2usize));
    let listed = WORKLOADS.iter().map(|&(n, r)| (n.to_string(), r));
    for (name, reps) in listed.chain(extra) {
        let name = name.as_str();
        if filter.as_deref().is_some_and(|f| !name.contains(f)) {
            continue;
        }
        let base = count(&exe, &dir, name, 0);
        let full = count(&exe, &dir, name, reps);
        let per = full.saturating_sub(base) as f64 / reps as f64;
        println!("{name:<34} {per:>16.0}  {reps:>5}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The instructions callgrind counts for `name` with `reps` repetitions (after the warm-up).
fn count(exe: &Path, dir: &Path, name: &str, reps: usize) -> u64 {
    let out = dir.join(format!("{name}.{reps}.out"));
    let status = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(exe)
        .env(WORKLOAD, format!("{name}:{reps}"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("run valgrind");
    assert!(status.success(), "{name}: valgrind or the workload failed");
    let text = std::fs::read_to_string(&out).expect("callgrind's output file");
    text.lines()
        .find_map(|l| l.strip_prefix("summary:").or_else(|| l.strip_prefix("totals:")))
        .and_then(|n| n.split_whitespace().next()?.parse().ok())
        .expect("a summary line in callgrind's output")
}

const DCS3: &str = include_str!("../data/cigre_dcs3.toml");

fn dcs3() -> Grid {
    parse_case(DCS3, "cigre_dcs3.toml").expect("shipped case")
}

fn meshed(buses: usize, pfcs: usize) -> Grid {
    generate(&GenerateOptions::new(buses, 1).with_pfcs(pfcs)).expect("generated grid")
}

/// Runs `name` once for warm-up and then `reps` times.
fn run(name: &str, reps: usize) {
    let opts = SolveOptions::default();
    match name {
        "dcs3_one_shot" => one_shot(&dcs3(), &opts, reps),
        "meshed_200_4_pfcs_one_shot" => one_shot(&meshed(200, 4), &opts, reps),
        "meshed_200_one_shot_solve" => one_shot_solve(&meshed(200, 0), &opts, reps),
        "meshed_200_4_pfcs_one_shot_solve" => one_shot_solve(&meshed(200, 4), &opts, reps),
        "meshed_10000_one_shot_solve" => one_shot_solve(&meshed(10_000, 0), &opts, reps),
        "meshed_10000_200_pfcs_one_shot_solve" => one_shot_solve(&meshed(10_000, 200), &opts, reps),
        "dcs3_prepared" => prepared(&dcs3(), &opts, reps),
        "meshed_200_prepared" => prepared(&meshed(200, 0), &opts, reps),
        "meshed_200_4_pfcs_prepared" => prepared(&meshed(200, 4), &opts, reps),
        "meshed_10000_prepared" => prepared(&meshed(10_000, 0), &opts, reps),
        "meshed_10000_200_pfcs_prepared" => prepared(&meshed(10_000, 200), &opts, reps),
        "read_2000_toml" => read_toml(&to_toml(&meshed(2000, 0)), reps),
        "n_minus_1_200" => n_minus_1(&meshed(200, 0), &opts, reps),
        other => match parse_meshed(other) {
            Some((buses, pfcs, kind)) => match kind {
                "prepared" => prepared(&meshed(buses, pfcs), &opts, reps),
                "one_shot_solve" => one_shot_solve(&meshed(buses, pfcs), &opts, reps),
                _ => one_shot(&meshed(buses, pfcs), &opts, reps),
            },
            None => panic!("unknown workload {other}"),
        },
    }
}

/// A workload named `meshed_<buses>[_<pfcs>_pfcs]_<prepared|one_shot_solve|one_shot>`, for one
/// not in the list: `cargo bench --bench instructions meshed_1000_8_pfcs_prepared`.
fn parse_meshed(name: &str) -> Option<(usize, usize, &str)> {
    let rest = name.strip_prefix("meshed_")?;
    let (buses, rest) = rest.split_once('_')?;
    let (pfcs, kind) = match rest.split_once("_pfcs_") {
        Some((p, kind)) => (p.parse().ok()?, kind),
        None => (0, rest),
    };
    matches!(kind, "prepared" | "one_shot_solve" | "one_shot").then_some((buses.parse().ok()?, pfcs, kind))
}

/// The validated grid to the report: `Grid::solve`.
fn one_shot(grid: &Grid, opts: &SolveOptions, reps: usize) {
    for _ in 0..=reps {
        black_box(black_box(grid).solve(opts).is_ok());
    }
}

/// The validated grid to the solved per-unit state, without the report: the network, the
/// problem (layout, Jacobian pattern), the workspace (symbolic analysis) and Newton, what the
/// issue's "one-shot" column measures against the prepared solve.
fn one_shot_solve(grid: &Grid, opts: &SolveOptions, reps: usize) {
    for _ in 0..=reps {
        let problem = Problem::from_network(Network::from_grid(black_box(grid)));
        let mut ws = problem.workspace(SolverKind::Auto);
        black_box(problem.solve_in(&mut ws, opts).iterations);
    }
}

/// The N-1 screen of every line, on one thread (so that the count does not depend on how
/// rayon shares the outages): `contingency`.
fn n_minus_1(grid: &Grid, opts: &SolveOptions, reps: usize) {
    let screen = ContingencyOptions {
        parallel: false,
        ..ContingencyOptions::default()
    };
    for _ in 0..=reps {
        black_box(contingency(black_box(grid), &screen, opts).cases.len());
    }
}

/// A case's text to the validated grid: `parse_case`.
fn read_toml(text: &str, reps: usize) {
    for _ in 0..=reps {
        black_box(parse_case(black_box(text), "case.toml").is_ok());
    }
}

/// A solve in a prepared problem and workspace.
fn prepared(grid: &Grid, opts: &SolveOptions, reps: usize) {
    let problem = Problem::from_network(Network::from_grid(grid));
    let mut ws = problem.workspace(SolverKind::Auto);
    for _ in 0..=reps {
        black_box(problem.solve_in(&mut ws, opts).iterations);
    }
}
