//! Criterion benchmarks: CIGRE DCS3 blocked and controlled, the conductance matrix, and generated
//! overlay grids of 200 buses (see benches/scaling.rs for larger ones). `cargo bench` runs them; medians are quoted in the README.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hvdcflow::network::conductance_matrix;
use hvdcflow::{
    generate, parse_case, GenerateOptions, Grid, Network, PfcOverride, Problem, SolveOptions, SolverKind,
};

const DCS3: &str = include_str!("../data/cigre_dcs3.toml");

fn dcs3() -> Grid {
    parse_case(DCS3, "cigre_dcs3.toml").expect("shipped case")
}

fn blocked(grid: &Grid) -> Grid {
    let ov: PfcOverride = "SPDC-1=blocked".parse().expect("override");
    grid.with_override(&ov).expect("valid")
}

fn bench_dcs3(c: &mut Criterion) {
    let opts = SolveOptions::default();
    let controlled = dcs3();
    let base = blocked(&controlled);
    let mut g = c.benchmark_group("dcs3");
    // Newton–Raphson alone on a prebuilt per-unit network (what a secondary controller re-runs).
    let net_c = Network::from_grid(&controlled);
    let net_b = Network::from_grid(&base);
    g.bench_function("newton_controlled", |b| {
        b.iter(|| {
            let p = Problem::new(black_box(&net_c));
            black_box(p.solve(&opts))
        })
    });
    g.bench_function("newton_blocked", |b| {
        b.iter(|| {
            let p = Problem::new(black_box(&net_b));
            black_box(p.solve(&opts))
        })
    });
    // A prepared problem and workspace reused across solves (pattern and factorization analysis
    // done once): what a time series or a contingency study repeats.
    let prob_c = Problem::new(&net_c);
    let mut ws_c = prob_c.workspace(SolverKind::Auto);
    g.bench_function("newton_controlled_prepared", |b| {
        b.iter(|| black_box(prob_c.solve_in(&mut ws_c, &opts).iterations))
    });
    let prob_b = Problem::new(&net_b);
    let mut ws_b = prob_b.workspace(SolverKind::Auto);
    g.bench_function("newton_blocked_prepared", |b| {
        b.iter(|| black_box(prob_b.solve_in(&mut ws_b, &opts).iterations))
    });
    // Validated grid → per-unit network → Newton → report in engineering units.
    g.bench_function("solve_report_controlled", |b| {
        b.iter(|| black_box(black_box(&controlled).solve(&opts)))
    });
    g.bench_function("solve_report_blocked", |b| {
        b.iter(|| black_box(black_box(&base).solve(&opts)))
    });
    g.bench_function("network_from_grid", |b| {
        b.iter(|| black_box(Network::from_grid(black_box(&controlled))))
    });
    g.bench_function("parse_and_validate", |b| {
        b.iter(|| black_box(parse_case(black_box(DCS3), "x")))
    });
    g.finish();
}

fn bench_meshed(c: &mut Criterion) {
    let opts = SolveOptions::default();
    // Realistic overlay grids (geographic neighbours), not the ring with random chords.
    let plain = generate(&GenerateOptions::new(200, 42)).expect("generated grid");
    let with_pfcs = generate(&GenerateOptions::new(200, 42).with_pfcs(4)).expect("generated grid");
    let net_plain = Network::from_grid(&plain);
    let net_pfcs = Network::from_grid(&with_pfcs);
    let mut g = c.benchmark_group("meshed_200");
    g.sample_size(30);
    g.bench_function("conductance_matrix", |b| {
        b.iter(|| black_box(conductance_matrix(net_plain.n_bus(), black_box(&net_plain.lines))))
    });
    g.bench_function("newton_no_pfc", |b| {
        b.iter(|| black_box(Problem::new(black_box(&net_plain)).solve(&opts)))
    });
    g.bench_function("newton_4_pfcs", |b| {
        b.iter(|| black_box(Problem::new(black_box(&net_pfcs)).solve(&opts)))
    });
    g.bench_function("solve_report_4_pfcs", |b| {
        b.iter(|| black_box(black_box(&with_pfcs).solve(&opts)))
    });
    g.finish();
}

fn bench_dcs3_matrix(c: &mut Criterion) {
    let net = Network::from_grid(&dcs3());
    c.bench_function("dcs3/conductance_matrix", |b| {
        b.iter(|| black_box(conductance_matrix(net.n_bus(), black_box(&net.lines))))
    });
}

criterion_group!(benches, bench_dcs3, bench_dcs3_matrix, bench_meshed);
criterion_main!(benches);
