//! Scaling study: generated grids of growing size, solved with the dense and the sparse LU.
//! Prints, per size, the time of each stage, the Newton iterations and the peak memory.
//!
//! ```sh
//! cargo run --release --example scaling -- 1000 10000 100000
//! ```
//!
//! Timings here are single runs for orientation; the figures quoted in the README come from the
//! criterion benches (`cargo bench --bench scaling`).

use std::time::Instant;

use hvdcflow::{generate, GenerateOptions, Network, Problem, SolveOptions, SolverKind};

/// Peak resident memory of this process, MiB (Linux; 0 elsewhere).
fn peak_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|k| k.parse::<f64>().ok()))
        })
        .map_or(0.0, |kib| kib / 1024.0)
}

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() {
        vec![200, 1000, 10_000]
    } else {
        sizes
    };
    println!("buses  pfcs  unknowns  nnz(J)  gen_ms  net_ms  problem_ms  first_ms  solve_us  solver  iters  peak_MiB");
    for &n in &sizes {
        for pfcs in [0, n / 50] {
            let t = Instant::now();
            let grid = match generate(&GenerateOptions::new(n, 1).with_pfcs(pfcs)) {
                Ok(g) => g,
                Err(e) => {
                    println!("{n}: {e}");
                    continue;
                }
            };
            let gen_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let net = Network::from_grid(&grid);
            let net_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let problem = Problem::from_network(net);
            let problem_ms = t.elapsed().as_secs_f64() * 1e3;
            for kind in [SolverKind::Dense, SolverKind::Sparse] {
                if kind == SolverKind::Dense && problem.dim() > 3000 {
                    continue;
                }
                let opts = SolveOptions {
                    solver: kind,
                    ..SolveOptions::default()
                };
                let mut ws = problem.workspace(kind);
                let t = Instant::now();
                problem.solve_in(&mut ws, &opts);
                let first_ms = t.elapsed().as_secs_f64() * 1e3;
                // Again in the same workspace: the symbolic analysis is reused.
                let reps = (20_000_000 / (n * 4).max(1)).clamp(1, 20_000);
                let t = Instant::now();
                for _ in 0..reps {
                    problem.solve_in(&mut ws, &opts);
                }
                let solve_ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
                let out = ws.outcome();
                println!(
                    "{n:>6} {pfcs:>5} {:>9} {:>7} {gen_ms:>7.1} {net_ms:>7.1} {problem_ms:>11.1} {first_ms:>9.2} {:>9.2}  {:<6} {:>5} {:>3}  {:>8.1}  {:?} {}",
                    problem.dim(),
                    problem.pattern().nnz(),
                    solve_ms * 1e3,
                    if kind == SolverKind::Dense { "dense" } else { "sparse" },
                    out.iterations,
                    out.factorizations,
                    peak_mib(),
                    out.termination,
                    out.mismatch_history.iter().map(|m| format!("{m:.0e}")).collect::<Vec<_>>().join(" "),
                );
            }
        }
    }
}
