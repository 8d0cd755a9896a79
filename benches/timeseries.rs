//! Criterion benchmark: the 8,760-step DCS3 year (`data/cigre_dcs3_year.csv`) with SPDC-1
//! controlling, through `hvdcflow::timeseries::run` (warm starts, parallel chunks). The profile is
//! parsed once outside the measurement. `cargo bench --bench timeseries`; the median is quoted in
//! the README section "Time series".

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hvdcflow::parse_case;
use hvdcflow::timeseries::{run, Profile, TimeSeriesOptions};

const DCS3: &str = include_str!("../data/cigre_dcs3.toml");
const YEAR: &str = include_str!("../data/cigre_dcs3_year.csv");

fn bench_year(c: &mut Criterion) {
    let grid = parse_case(DCS3, "cigre_dcs3.toml").expect("shipped case");
    let profile = Profile::parse(YEAR, "cigre_dcs3_year.csv", &grid).expect("shipped profile");
    let parallel = TimeSeriesOptions::default();
    let sequential = TimeSeriesOptions {
        parallel: false,
        ..TimeSeriesOptions::default()
    };
    let check = run(&grid, &profile, &parallel).expect("run");
    assert!(check.len() == 8760 && check.iter().all(|s| s.converged));
    let mut g = c.benchmark_group("timeseries");
    g.sample_size(10);
    g.bench_function("dcs3_year_parallel", |b| {
        b.iter(|| black_box(run(&grid, black_box(&profile), &parallel).expect("run")))
    });
    g.bench_function("dcs3_year_sequential", |b| {
        b.iter(|| black_box(run(&grid, black_box(&profile), &sequential).expect("run")))
    });
    g.bench_function("dcs3_year_parse", |b| {
        b.iter(|| black_box(Profile::parse(black_box(YEAR), "year", &grid).expect("parse")))
    });
    g.finish();
}

criterion_group!(benches, bench_year);
criterion_main!(benches);
