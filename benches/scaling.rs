//! Scaling of one Newton solve on generated overlay grids (`hvdcflow::generate`): 200, 1,000,
//! 10,000 and 100,000 buses, without PFCs and with n/50 PFCs in power mode, on the dense and the
//! sparse path where sensible. Each measurement is a solve in a prepared problem and workspace
//! (pattern and symbolic analysis done once, as a time series or contingency study reuses them);
//! `prepare` measures building them, and `one_shot` the whole way from the validated grid to the
//! solved state (network, problem, workspace, Newton), up to 10,000 buses. Medians are quoted in the README's scaling table.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use hvdcflow::{generate, GenerateOptions, Network, Problem, SolveOptions, SolverKind};

fn bench_scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("scaling");
    g.sample_size(10);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(3));
    for n in [200usize, 1_000, 10_000, 100_000] {
        for pfcs in [0, n / 50] {
            let grid = generate(&GenerateOptions::new(n, 1).with_pfcs(pfcs)).expect("generated grid");
            let net = Network::from_grid(&grid);
            let problem = Problem::from_network(net.clone());
            let label = format!("{n}_buses_{pfcs}_pfcs");
            let kinds: &[SolverKind] = if n <= 1_000 {
                &[SolverKind::Dense, SolverKind::Sparse]
            } else {
                &[SolverKind::Sparse]
            };
            for &kind in kinds {
                let opts = SolveOptions {
                    solver: kind,
                    ..SolveOptions::default()
                };
                let mut ws = problem.workspace(kind);
                assert!(problem.solve_in(&mut ws, &opts).converged());
                let name = if kind == SolverKind::Dense {
                    "dense"
                } else {
                    "sparse"
                };
                g.bench_with_input(BenchmarkId::new(name, &label), &(), |b, _| {
                    b.iter(|| black_box(problem.solve_in(&mut ws, &opts).iterations))
                });
            }
            // One-shot: the validated grid to the solved state (network, problem with its pattern,
            // workspace with its symbolic analysis, Newton), against the prepared solve above.
            if n <= 10_000 {
                let opts = SolveOptions::default();
                g.bench_with_input(BenchmarkId::new("one_shot", &label), &(), |b, _| {
                    b.iter(|| {
                        let p = Problem::from_network(Network::from_grid(black_box(&grid)));
                        let mut ws = p.workspace(SolverKind::Auto);
                        black_box(p.solve_in(&mut ws, &opts).iterations)
                    })
                });
            }
            if n >= 10_000 {
                g.bench_with_input(BenchmarkId::new("prepare", &label), &(), |b, _| {
                    b.iter(|| {
                        let p = Problem::from_network(black_box(&net).clone());
                        black_box(p.workspace(SolverKind::Sparse).is_sparse())
                    })
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, bench_scaling);
criterion_main!(benches);
