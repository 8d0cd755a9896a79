//! Generates `data/cigre_dcs3_year.csv`: one year (8,760 hours of 2025) of set-points for CIGRE
//! DCS3 (`data/cigre_dcs3.toml`), deterministic for the fixed seed.
//!
//! ```sh
//! cargo run --release --example dcs3_year -- data/cigre_dcs3_year.csv
//! ```
//!
//! The model (also in the README section "Time series"):
//!
//! - **Wind** at Bb-C2 (450 MW installed) and Bb-D1 (950 MW), the case's values. The hourly wind
//!   speed at hub height of each farm is `v = μ(t) + σ·z`, where `z` is a standard AR(1) process
//!   with lag-one correlation 0.97 per hour (weather systems lasting days); the two farms share a
//!   common AR(1) component (correlation 0.85 between them). `μ(t)` is 9.5 m/s with a ±1.5 m/s
//!   seasonal swing (windiest in January) and a ±0.3 m/s daily swing; `σ` = 3.6 m/s. A farm power
//!   curve maps speed to power: nothing below 3.5 m/s, cubic up to rated power at 12.5 m/s, rated up
//!   to 25 m/s, shut-down above; times 0.95 availability and wake/electrical losses.
//! - **Demand** at Bb-B1 (case 250 MW) and Bb-B2 (200 MW): the case value times a seasonal factor
//!   (1 ± 0.12, highest in mid-January), a daily shape (night trough 0.72, morning and evening
//!   peaks 1.15 and 1.25 of the mean), 0.9 on weekends, and ±3 % AR(1) noise.
//! - **SPDC-1** target: the power received at Bb-B4s from line B1–B4s,
//!   `p_target_pu = clamp((|P_B2| + 0.2·P_wind) / 500 MW, 0.3, 0.9)`: Bb-B2's demand plus a fifth of
//!   the wind infeed is routed through B1–B4s, relieving the cable A1–B4 from the slack.
//!
//! The slack Bb-A1 takes the balance. The example prints the capacity factors and ranges to
//! standard error.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::io::Write as _;

use hvdcflow::generate::SplitMix64;

/// The fixed seed of the shipped profile.
const SEED: u64 = 2025;
/// Hours in the (non-leap) year.
const HOURS: usize = 8760;

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut SplitMix64) -> f64 {
    let u1 = rng.uniform(f64::MIN_POSITIVE, 1.0);
    let u2 = rng.uniform(0.0, 1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

/// Farm output per unit of installed capacity at hub wind speed `v` (m/s).
fn power_curve(v: f64) -> f64 {
    let (cut_in, rated, cut_out) = (3.5_f64, 12.5_f64, 25.0);
    let p = if v < cut_in || v >= cut_out {
        0.0
    } else if v >= rated {
        1.0
    } else {
        (v.powi(3) - cut_in.powi(3)) / (rated.powi(3) - cut_in.powi(3))
    };
    0.95 * p
}

/// Daily demand shape by hour (mean 1 over the day, approximately).
fn daily(hour: f64) -> f64 {
    let bump = |centre: f64, width: f64| (-((hour - centre) / width).powi(2)).exp();
    0.72 + 0.43 * bump(8.5, 2.5) + 0.53 * bump(19.0, 2.5) + 0.25 * bump(13.5, 3.5)
}

/// `YYYY-MM-DDTHH:00` of hour `h` of 2025.
fn timestamp(h: usize) -> String {
    const DAYS: [usize; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let (mut day, hour) = (h / 24, h % 24);
    let mut month = 0;
    while day >= DAYS[month] {
        day -= DAYS[month];
        month += 1;
    }
    format!("2025-{:02}-{:02}T{:02}:00", month + 1, day + 1, hour)
}

fn main() {
    let mut rng = SplitMix64::new(SEED);
    let phi: f64 = 0.97;
    let innov = (1.0 - phi * phi).sqrt();
    let (mut common, mut own_c, mut own_d) = (normal(&mut rng), normal(&mut rng), normal(&mut rng));
    let mut noise = [0.0f64; 2];
    let rho: f64 = 0.85;
    let mut text = String::from("step,Bb-C2.p_mw,Bb-D1.p_mw,Bb-B1.p_mw,Bb-B2.p_mw,SPDC-1.p_target_pu\n");
    let (mut e_c, mut e_d, mut max_wind, mut max_load, mut min_t, mut max_t) =
        (0.0, 0.0, 0.0f64, 0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for h in 0..HOURS {
        let day = h as f64 / 24.0;
        let hour = (h % 24) as f64;
        // Monday = 0; 1 January 2025 is a Wednesday (2), so 5 and 6 are Saturday and Sunday.
        let weekday = (h / 24 + 2) % 7;
        let weekend = weekday >= 5;
        common = phi * common + innov * normal(&mut rng);
        own_c = phi * own_c + innov * normal(&mut rng);
        own_d = phi * own_d + innov * normal(&mut rng);
        let season = (2.0 * PI * (day - 15.0) / 365.0).cos();
        let mu = 9.5 + 1.5 * season + 0.3 * (2.0 * PI * (hour - 15.0) / 24.0).cos();
        let sigma = 3.6;
        let z_c = rho.sqrt() * common + (1.0 - rho).sqrt() * own_c;
        let z_d = rho.sqrt() * common + (1.0 - rho).sqrt() * own_d;
        let p_c = 450.0 * power_curve((mu + sigma * z_c).max(0.0));
        let p_d = 950.0 * power_curve((mu + sigma * z_d).max(0.0));
        let mut load = [0.0; 2];
        for (k, base) in [250.0, 200.0].into_iter().enumerate() {
            noise[k] = 0.9 * noise[k] + 0.03 * (1.0f64 - 0.81).sqrt() * normal(&mut rng);
            let week = if weekend { 0.9 } else { 1.0 };
            load[k] = base * (1.0 + 0.12 * season) * daily(hour) * week * (1.0 + noise[k]);
        }
        let target = ((load[1] + 0.2 * (p_c + p_d)) / 500.0).clamp(0.3, 0.9);
        e_c += p_c;
        e_d += p_d;
        max_wind = max_wind.max(p_c + p_d);
        max_load = max_load.max(load[0] + load[1]);
        min_t = min_t.min(target);
        max_t = max_t.max(target);
        let _ = writeln!(
            text,
            "{},{:.3},{:.3},{:.3},{:.3},{:.6}",
            timestamp(h),
            p_c,
            p_d,
            -load[0],
            -load[1],
            target
        );
    }
    let msg = format!(
        "capacity factors: Bb-C2 {:.3}, Bb-D1 {:.3}; peak wind {:.0} MW; peak demand {:.0} MW; SPDC-1 target {:.3}..{:.3} pu",
        e_c / (450.0 * HOURS as f64),
        e_d / (950.0 * HOURS as f64),
        max_wind,
        max_load,
        min_t,
        max_t
    );
    let _ = writeln!(std::io::stderr(), "{msg}");
    match std::env::args().nth(1) {
        Some(path) => {
            if let Err(e) = std::fs::write(&path, &text) {
                let _ = writeln!(std::io::stderr(), "error: cannot write {path}: {e}");
                std::process::exit(1);
            }
        }
        None => {
            let _ = std::io::stdout().write_all(text.as_bytes());
        }
    }
}
