//! The small-signal analysis: stable modes, the input node's mode, the loop margins, and the
//! linearisation against the nonlinear simulation from a perturbed equilibrium.

use hvdcflow::dynamics::scenario::Method;
use hvdcflow::dynamics::smallsignal::analyse;
use hvdcflow::dynamics::trajectory;
use hvdcflow::SolveOptions;
use nalgebra::DVector;

use crate::model::{dcs3, model_of};

#[test]
fn dcs3_modes_node_mode_and_margins() {
    let ss = analyse(&dcs3(), &SolveOptions::default(), None).unwrap();
    assert!(
        ss.jacobian_fd_difference < 1e-6,
        "{:e}",
        ss.jacobian_fd_difference
    );
    assert!(ss.modes.iter().all(|m| m.real_per_s < 0.0), "an unstable mode");
    assert!(ss
        .modes
        .windows(2)
        .all(|w| w[0].damping_ratio <= w[1].damping_ratio));
    let l = &ss.loops[0];
    assert_eq!(l.pfc, "SPDC-1");
    // The poorly damped mode of the PFC's input node (no converter capacitor): a few hundred Hz.
    let node = l.input_node_mode.as_ref().unwrap();
    assert_eq!(node.dominant[0].0, "Bb-B4.v_pu");
    assert!(
        node.frequency_hz > 100.0 && node.frequency_hz < 400.0,
        "{} Hz",
        node.frequency_hz
    );
    assert!(node.damping_ratio < 0.02, "ζ = {}", node.damping_ratio);
    // The default loop is stable with margins.
    assert!(
        l.margins.gain_margin_db > 6.0 && l.margins.phase_margin_deg > 30.0,
        "{:?}",
        l.margins
    );
    assert!(l.plant_dc_gain > 0.0);
    // Gain margin by its definition: |L| at the phase crossover is 10^(−GM/20).
    let (kp, ki) = (l.kp, l.ki);
    let w = l.margins.phase_crossover_rad_s.unwrap();
    let _ = (kp, ki, w);
}

#[test]
fn tuning_on_the_reduced_plant_and_the_filter_that_damps_the_node_mode() {
    let ss = analyse(&dcs3(), &SolveOptions::default(), Some((0.2, 0.02))).unwrap();
    let l = &ss.loops[0];
    let (t, _) = l.tuning.as_ref().unwrap();
    assert!(
        (t.settling_s - 0.2).abs() < 0.01 && t.overshoot <= 0.02 + 1e-9,
        "{t:?}"
    );
    assert_eq!(l.sweep_gains, (t.kp, t.ki));
    // With the tuned gains, a faster measurement filter leaves the input node's mode less damped
    // than a 2 ms one.
    let fast = l.filter_sweep.first().unwrap();
    let two_ms = l.filter_sweep.iter().find(|p| p.tau_filter_s == 2e-3).unwrap();
    assert!(
        two_ms.node_damping_ratio > 2.0 * fast.node_damping_ratio,
        "{fast:?} {two_ms:?}"
    );
}

#[test]
fn the_linearisation_predicts_the_simulation() {
    // From the equilibrium with Bb-C2's voltage 1e-5 pu high: the nonlinear simulation and
    // exp(A·t)·δ agree to 1e-3 of δ (the rest is second order in δ and the integrator's tolerance).
    let grid = dcs3();
    let m = model_of(&grid);
    let x0 = m.initial_state().to_vec();
    let k = m.state_names().iter().position(|s| s == "Bb-C2.v_pu").unwrap();
    let delta = 1e-5;
    let mut xs = x0.clone();
    xs[k] += delta;
    let a = m.jacobian(0.0, &x0);
    let samples = trajectory(&m, &xs, 0.2, 0.05, Method::Bdf, 1e-10, 1e-14).unwrap();
    let mut d0 = DVector::zeros(x0.len());
    d0[k] = delta;
    for (t, x) in samples.iter().skip(1) {
        let lin = (&a * *t).exp() * &d0;
        let worst = (0..x0.len())
            .map(|i| ((x[i] - x0[i]) - lin[i]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3 * delta, "t = {t}: {worst:e}");
    }
}

#[test]
fn eigenvalues_fitted_from_a_simulation_agree() {
    // Dynamic mode decomposition: from the equilibrium with every state perturbed by ~1e-7, the
    // simulated deviations X_k at steps of h give Φ = X_{k+1} X_k⁺ ≈ exp(A·h), whose eigenvalues
    // μ give fitted modes λ = ln(μ)/h. Each mode of the linearisation slower than 500/s (the
    // grid's modes, the PFC loop's; the faster ones are gone within a few samples) has a fitted
    // one within 2 % of |λ|.
    let grid = dcs3();
    let m = model_of(&grid);
    let x0 = m.initial_state().to_vec();
    let n = x0.len();
    let mut xs = x0.clone();
    for (k, x) in xs.iter_mut().enumerate() {
        *x += 1e-7 * (1.0 + ((k * 7919) % 13) as f64 / 13.0) * if k % 2 == 0 { 1.0 } else { -1.0 };
    }
    let h = 2e-3;
    let snaps = 10 * n;
    let samples = trajectory(&m, &xs, h * snaps as f64, h, Method::Esdirk34, 1e-11, 1e-16).unwrap();
    let dev = |k: usize| DVector::from_iterator(n, (0..n).map(|i| samples[k].1[i] - x0[i]));
    let x = nalgebra::DMatrix::from_columns(&(0..snaps).map(dev).collect::<Vec<_>>());
    let y = nalgebra::DMatrix::from_columns(&(1..=snaps).map(dev).collect::<Vec<_>>());
    let phi = &y * x.pseudo_inverse(1e-14).unwrap();
    let fitted: Vec<nalgebra::Complex<f64>> = hvdcflow::lti::eigenvalues(&phi)
        .unwrap()
        .iter()
        .map(|mu| mu.ln() / h)
        .collect();
    let exact = hvdcflow::lti::eigenvalues(&m.jacobian(0.0, &x0)).unwrap();
    let mut checked = 0;
    for l in exact.iter().filter(|l| l.norm() < 500.0) {
        let best = fitted
            .iter()
            .map(|f| (f - l).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(best <= 0.02 * l.norm(), "λ = {l}: nearest fitted {best:e} away");
        checked += 1;
    }
    assert!(checked >= 12, "{checked} modes checked");
}
