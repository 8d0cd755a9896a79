//! Linear time-invariant systems: the grid-agnostic math of the small-signal analysis.
//!
//! Nothing here knows about grids; the dynamics module linearises the averaged model and hands this
//! module matrices, transfer functions and frequency responses.
//!
//! # Transfer functions ([`Tf`])
//!
//! `G(s) = N(s)/D(s)` with the coefficients in **ascending** powers of `s`
//! (`num = [n0, n1, …]` is `n0 + n1·s + …`). Constructors: [`Tf::gain`], [`Tf::first_order`]
//! (`K/(τs + 1)`), [`Tf::pi`] (`kp + ki/s = (ki + kp·s)/s`), [`Tf::pade2`] (the second-order Padé
//! delay `(1 − sT/2 + s²T²/12)/(1 + sT/2 + s²T²/12)`). Interconnections: series `G1·G2`, parallel
//! `G1 + G2`, unity negative feedback `G/(1 + G) = N/(D + N)`. Poles are the eigenvalues of the
//! companion matrix of `D` (balanced, then the QR algorithm). The step response is the **exact**
//! zero-order-hold discretisation of the controllable canonical realisation (a step is constant
//! between samples, so it is exact up to rounding): `x[k+1] = Φ·x[k] + Γ`, `y[k] = C·x[k] + D`, with
//! `[[Φ, Γ], [0, 1]] = exp([[A, B], [0, 0]]·Δt)`.
//!
//! # State-space models ([`StateSpace`])
//!
//! `ẋ = A·x + B·u`, `y = C·x + D·u`, one input and one output: `G(s) = C·(sI − A)⁻¹·B + D` through the
//! Hessenberg form `A = Q·H·Qᵀ` computed once (`O(n²)` per frequency), the poles are the eigenvalues
//! of `A`, the step response the same exact zero-order hold as for a [`Tf`].
//!
//! # Stability margins ([`margins`])
//!
//! On any open-loop frequency response `L(jω)` (a closure: a transfer function, a grid model's
//! `C(jωI − A)⁻¹B` times a controller, an exact delay `e^{−jωT}`): a log-spaced scan of
//! `[ω_min, ω_max]`, refined adaptively where the phase or the magnitude moves fast, the phase
//! unwrapped from its principal value at `ω_min`, each crossing refined by bisection in `log ω`.
//!
//! * gain crossover `ω_gc`: `|L(jω_gc)| = 1`; phase margin `PM = 180° + ∠L(jω_gc)`, the angle wrapped
//!   into `(−180°, 180°]` (positive: stable side for an open-loop stable `L`);
//! * phase crossover `ω_pc`: `∠L(jω_pc) = −180° + k·360°` for any integer `k` (−180°, −540°, … are all
//!   crossings); gain margin `GM_dB = −20·log10|L(jω_pc)|` (positive: the loop gain can rise by that
//!   much);
//! * each margin is the **minimum** over all its crossings, and is `f64::INFINITY` (with no crossover
//!   frequency) when there is no crossing in the range.
//!
//! # Step metrics and PI tuning ([`settling_time_s`], [`overshoot`], [`tune_pi`])
//!
//! Samples are `(t_s, y)` pairs; the step is taken to occur at the first sample and to end at the
//! last one: `y0 = y(first)`, `y∞ = y(last)`, amplitude `A = y∞ − y0`. Settling time: the time after
//! the first sample at which `|y − y∞|` leaves the band `band·|A|` for the last time (linear
//! interpolation between samples). Overshoot: `max(0, max_t (y − y∞)·sign A)/|A|`, a fraction.
//!
//! The PI tuner places the closed-loop pole of a first-order model `K/(τs + 1)` of the plant (`K` the
//! DC gain, `τ` the plant's mean residence time `T_ar = d1/d0 − n1/n0`, exact for a first-order lag,
//! `T` for a Padé delay) by cancelling the plant pole with the PI zero (`ki/kp = 1/τ`), which leaves
//! `1/(τ_cl·s + 1)` with `τ_cl = τ/(K·kp)` and a 2 % settling time `τ_cl·ln 50`:
//! `ki = ln 50/(K·t_s)`, `kp = τ·ki`. When the full plant misses the specification with those gains
//! (settling off by more than 1 %, or too much overshoot), the best point of a 9×9 grid spanning a
//! factor `e²` either way of each gain starts a Nelder–Mead search on `(ln kp, ln ki)` that minimises
//! `ln²(t_s/t_s,target)`, plus `1 + 10⁴·(OS − OS_max)²` when the overshoot exceeds its bound, on the
//! exact step response of the closed loop; it stops once the settling time is within 0.5 %.
//!
//! # Modal analysis ([`modes`])
//!
//! For `ẋ = A·x`: eigenvalues `λ` of the balanced `A` by nalgebra's real Schur decomposition (the QR
//! algorithm), right eigenvectors `r` (`A·r = λ·r`) and left eigenvectors `l` (`lᵀ·A = λ·lᵀ`) by complex
//! inverse iteration on the Hessenberg forms of the balanced `A` and of its transpose (`O(n²)` per
//! eigenvalue). Frequency `f = |Im λ|/(2π)`, damping ratio `ζ = −Re λ/|λ|` (`0` for `λ = 0`), and the
//! participation of state `k` in mode `i` the **magnitude** convention `p_ki = |l_ki·r_ki| /
//! Σ_k |l_ki·r_ki|` (invariant under the balancing's diagonal similarity; sums to 1).
//!
//! The inverse iteration factorises `H − λI` with a Hessenberg LU (one multiplier per column,
//! `O(n²)`) rather than a dense complex LU (`O(n³)` per eigenvalue, `O(n⁴)` in all). When nalgebra's
//! QR iteration stalls (it deflates relative to the two neighbouring diagonal entries, which fails
//! when both tend to zero), it is rerun on `A + σI`, `σ = 2‖A‖∞`, and the eigenvalues shifted back.

mod error;
mod margins;
mod modes;
mod poly;
mod ss;
mod step;
mod tf;

pub use error::LtiError;
pub use margins::{margins, margins_including, Margins};
pub use modes::{eigenvalues, modes, Mode};
pub use ss::StateSpace;
pub use step::{overshoot, settling_time_s, tune_pi, PiPlant, PiTuning};
pub use tf::Tf;

/// The complex number type of the module: num-complex's `Complex<f64>` (re-exported by nalgebra).
pub use nalgebra::Complex;
