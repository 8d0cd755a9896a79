//! Planning studies: a 1,000-point warm-started sweep on DCS3, the N-1 screen (every line out,
//! PFCs blocked and controlling) of the 200-bus (4 PFCs) and the 2,000-bus (no PFC) generated
//! grids, and `place` (every line end ranked on the base case's factorization) on generated grids
//! of 2,000 and 10,000 buses with n/50 PFCs.

use criterion::{criterion_group, criterion_main, Criterion};
use hvdcflow::studies::{
    contingency, place, sweep, ContingencyOptions, PlaceOptions, SweepQuantity, SweepSpec,
};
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
    // `hvdcflow generate 2000 --seed 1`, then `contingency`: target ≤ 2 s. The line outages that
    // keep the structure solve on the base case's problem (ContingencyOptions::reuse).
    let grid = generate(&GenerateOptions::new(2000, 1)).unwrap();
    c.bench_function("n_minus_1_generated_2000", |b| {
        b.iter(|| {
            let r = contingency(&grid, &ContingencyOptions::default(), &options);
            assert!(r.work.reused > 0);
            r
        })
    });
    // `hvdcflow generate N --seed 1 --pfcs N/50`; targets ≤ 0.5 s (2,000) and ≤ 5 s (10,000).
    for n in [2000, 10_000] {
        let grid = generate(&GenerateOptions::new(n, 1).with_pfcs(n / 50)).unwrap();
        c.bench_function(&format!("place_generated_{n}"), |b| {
            b.iter(|| {
                let r = place(&grid, &PlaceOptions::default(), &options).unwrap();
                assert!(r.candidates.iter().any(|c| c.n_h.is_some()));
                r
            })
        });
    }
}

criterion_group! {
    name = studies;
    config = Criterion::default().sample_size(10);
    targets = benches
}
criterion_main!(studies);
