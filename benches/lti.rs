//! Linear analysis (`hvdcflow::lti`): modal analysis of dense 50- and 200-state matrices, the
//! margins of a PI + first-order-plus-delay loop (exact delay) and of a PI times a 60-state model, and the PI tuner on a plant with two
//! lags and a Padé delay (grid + Nelder–Mead path).

use criterion::{criterion_group, criterion_main, Criterion};
use hvdcflow::lti::{margins, modes, tune_pi, Complex, StateSpace, Tf};
use nalgebra::{DMatrix, DVector};

/// A pseudo-random dense matrix with a shifted diagonal (a fixed LCG, so runs compare).
fn dense(n: usize) -> DMatrix<f64> {
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    DMatrix::from_fn(n, n, |i, j| rnd() - if i == j { 3.0 } else { 0.0 })
}

fn benches(c: &mut Criterion) {
    for n in [50, 200] {
        let a = dense(n);
        c.bench_function(&format!("lti_modes_dense_{n}"), |b| b.iter(|| modes(&a).unwrap()));
    }
    let open = Tf::pi(1.5, 3.75)
        .unwrap()
        .series(&Tf::first_order(2.0, 0.4).unwrap())
        .unwrap();
    c.bench_function("lti_margins_pi_fopdt", |b| {
        b.iter(|| margins(|w| open.freq(w) * Complex::new(0.0, -0.05 * w).exp(), 1e-2, 1e4).unwrap())
    });
    // A PI times a dense 60-state model (the size of a linearised DCS3): every frequency through the
    // Hessenberg form, O(n²).
    let ss = StateSpace::new(
        dense(60),
        DVector::from_element(60, 1.0),
        DVector::from_fn(60, |i, _| if i % 2 == 0 { 1.0 } else { -0.5 }),
        0.0,
    )
    .unwrap();
    let pi = Tf::pi(2.0, 5.0).unwrap();
    c.bench_function("lti_margins_pi_statespace_60", |b| {
        b.iter(|| margins(|w| pi.freq(w) * ss.freq(w), 1e-2, 1e4).unwrap())
    });
    let plant = Tf::first_order(1.5, 0.05)
        .unwrap()
        .series(&Tf::first_order(1.0, 0.02).unwrap())
        .unwrap()
        .series(&Tf::pade2(0.01).unwrap())
        .unwrap();
    c.bench_function("lti_tune_pi_two_lags_pade", |b| {
        b.iter(|| tune_pi(&plant, 0.2, 0.02).unwrap())
    });
}

criterion_group!(lti, benches);
criterion_main!(lti);
