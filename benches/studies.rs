//! Planning studies: a 1,000-point warm-started sweep on DCS3 and the N-1 screen (every line out,
//! PFCs blocked and controlling) of the 200-bus generated grid.

use criterion::{criterion_group, criterion_main, Criterion};
use hvdcflow::studies::{contingency, sweep, ContingencyOptions, SweepQuantity, SweepSpec};
use hvdcflow::{generate, parse_case, GenerateOptions, SolveOptions};

fn benches(c: &mut Criterion) {
    let dcs3 = parse_case(include_str!("../data/cigre_dcs3.toml"), "cigre_dcs3.toml").unwrap();
    let spec = SweepSpec {
        pfc: "SPDC-1".into(),
        quantity: SweepQuantity::PPu,
        from: 0.0,
        to: 1.0,
        steps: 1000,
    };
    let options = SolveOptions::default();
    c.bench_function("sweep_dcs3_1000_points", |b| {
        b.iter(|| {
            let s = sweep(&dcs3, &spec, &options).unwrap();
            assert!(s.points.iter().all(|p| p.converged));
            s
        })
    });
    let grid = generate(&GenerateOptions::new(200, 1).with_pfcs(4)).unwrap();
    c.bench_function("n_minus_1_generated_200", |b| {
        b.iter(|| contingency(&grid, &ContingencyOptions::default(), &options))
    });
}

criterion_group! {
    name = studies;
    config = Criterion::default().sample_size(10);
    targets = benches
}
criterion_main!(studies);
