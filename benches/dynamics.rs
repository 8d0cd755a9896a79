//! Criterion benchmark: the paper's two 10 s scenarios through `hvdcflow::dynamics::simulate`
//! (ESDIRK34, the shipped tolerances, 1 ms output), and the small-signal analysis of DCS3 (modes and the
//! PFC loop's margins; with the tuning and the filter sweep as its own line).
//! `cargo bench --bench dynamics`; the medians are quoted in the README section "Dynamics".

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hvdcflow::dynamics::smallsignal::analyse;
use hvdcflow::dynamics::{simulate, Scenario};
use hvdcflow::{parse_case, SolveOptions};

const DCS3: &str = include_str!("../data/cigre_dcs3.toml");
const STEP: &str = include_str!("../data/cigre_dcs3_pfc_step.toml");
const WIND: &str = include_str!("../data/cigre_dcs3_wind_drop.toml");

fn bench_dynamics(c: &mut Criterion) {
    let grid = parse_case(DCS3, "cigre_dcs3.toml").expect("shipped case");
    let options = SolveOptions::default();
    let mut g = c.benchmark_group("dynamics");
    g.sample_size(10);
    for (name, text) in [("pfc_step_10s", STEP), ("wind_drop_10s", WIND)] {
        let sc = Scenario::parse(text, name, &grid).expect("shipped scenario");
        g.bench_function(name, |b| {
            b.iter(|| black_box(simulate(&grid, black_box(&sc), &options, &mut |_| {}).expect("simulates")))
        });
    }
    g.sample_size(30);
    g.bench_function("smallsignal_dcs3", |b| {
        b.iter(|| black_box(analyse(black_box(&grid), &options, None).expect("analyses")))
    });
    g.bench_function("smallsignal_dcs3_tuned_with_filter_sweep", |b| {
        b.iter(|| black_box(analyse(black_box(&grid), &options, Some((0.2, 0.02))).expect("analyses")))
    });
    g.finish();
}

criterion_group!(benches, bench_dynamics);
criterion_main!(benches);
