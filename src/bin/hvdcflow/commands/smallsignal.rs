//! `hvdcflow smallsignal`: the modes of the averaged model at the power flow and each PFC power
//! loop's margins, as tables, JSON or CSV.

use hvdcflow::dynamics::smallsignal::{analyse, LoopReport, ModeReport, SmallSignal};
use hvdcflow::dynamics::DynamicsError;
use hvdcflow::{load_case, SolveOptions};
use serde_json::{json, Value};

use crate::args::{OutputFormat, Smallsignal};
use crate::exit::{Failure, Kind, Outcome};
use crate::output::{case_name, shown, write_dir, Sink};

pub fn run(a: &Smallsignal, sink: &Sink) -> Result<Outcome, Failure> {
    if let Some(t) = a.settling {
        if !(t.is_finite() && t > 0.0) {
            return Err(Failure::usage(format!(
                "--settling {t}: must be a positive number of seconds"
            )));
        }
    }
    if !(a.overshoot.is_finite() && (0.0..1.0).contains(&a.overshoot)) {
        return Err(Failure::usage(format!(
            "--overshoot {}: must be a fraction from 0 to below 1",
            a.overshoot
        )));
    }
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let ss = analyse(
        &grid,
        &SolveOptions::default(),
        a.settling.map(|t| (t, a.overshoot)),
    )
    .map_err(|e| match e {
        DynamicsError::Unsupported { .. } => Failure::invalid(e),
        _ => Failure::new(Kind::SolveFailed, format!("{}: {e}", case_name(&a.case))),
    })?;
    if let Some(dir) = &a.output_dir {
        write_dir(
            dir,
            &[
                ("modes.csv", modes_csv(&ss)),
                ("loops.csv", loops_csv(&ss)),
                ("summary.csv", summary_csv(&ss)),
            ],
        )
        .map_err(|e| e.failure(dir, None))?;
        sink.info(&format!(
            "wrote modes.csv, loops.csv and summary.csv to {}",
            shown(dir)
        ));
    }
    sink.info(&format!(
        "{}: {} states, {} modes, {} PFC loops; analytic Jacobian within {:.1e} of finite differences",
        case_name(&a.case),
        ss.states.len(),
        ss.modes.len(),
        ss.loops.len(),
        ss.jacobian_fd_difference
    ));
    match a.out.format(a.output_dir.is_some()) {
        None => {}
        Some(OutputFormat::Table) => sink.emit(&table(&ss))?,
        Some(OutputFormat::Json) => sink.emit(&(json_doc(&ss).to_string() + "\n"))?,
        Some(OutputFormat::Csv) => sink.emit(&modes_csv(&ss))?,
    }
    Ok(Outcome::Done)
}

fn num(x: f64) -> Value {
    if x.is_finite() {
        Value::from(x)
    } else {
        Value::Null
    }
}

fn hz(w: Option<f64>) -> Value {
    w.map_or(Value::Null, |w| num(w / (2.0 * std::f64::consts::PI)))
}

fn mode_json(m: &ModeReport) -> Value {
    json!({
        "real_per_s": num(m.real_per_s),
        "imag_rad_s": num(m.imag_rad_s),
        "frequency_hz": num(m.frequency_hz),
        "damping_ratio": num(m.damping_ratio),
        "dominant": m.dominant.iter().map(|(s, p)| json!({"state": s, "participation": num(*p)})).collect::<Vec<_>>(),
    })
}

fn loop_json(l: &LoopReport) -> Value {
    json!({
        "pfc": l.pfc,
        "kp": num(l.kp),
        "ki": num(l.ki),
        "plant_dc_gain": num(l.plant_dc_gain),
        "gain_margin_db": num(l.margins.gain_margin_db),
        "phase_crossover_hz": hz(l.margins.phase_crossover_rad_s),
        "phase_margin_deg": num(l.margins.phase_margin_deg),
        "gain_crossover_hz": hz(l.margins.gain_crossover_rad_s),
        "input_node_mode": l.input_node_mode.as_ref().map_or(Value::Null, mode_json),
        "filter_sweep": {
            "kp": num(l.sweep_gains.0),
            "ki": num(l.sweep_gains.1),
            "points": l.filter_sweep.iter().map(|p| json!({
                "tau_filter_s": p.tau_filter_s,
                "node_damping_ratio": num(p.node_damping_ratio),
                "least_damping_ratio": num(p.least_damping_ratio),
                "gain_margin_db": num(p.margins.gain_margin_db),
                "phase_margin_deg": num(p.margins.phase_margin_deg),
            })).collect::<Vec<_>>(),
        },
        "tuning": l.tuning.as_ref().map_or(Value::Null, |(t, m)| json!({
            "kp": num(t.kp), "ki": num(t.ki), "settling_s": num(t.settling_s), "overshoot": num(t.overshoot),
            "gain_margin_db": num(m.gain_margin_db), "phase_margin_deg": num(m.phase_margin_deg),
        })),
    })
}

/// The JSON document (an infinite margin, no crossing, is `null`).
fn json_doc(ss: &SmallSignal) -> Value {
    json!({
        "states": ss.states,
        "jacobian_fd_difference": num(ss.jacobian_fd_difference),
        "modes": ss.modes.iter().map(mode_json).collect::<Vec<_>>(),
        "loops": ss.loops.iter().map(loop_json).collect::<Vec<_>>(),
        "exit_status": 0,
    })
}

fn f(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "inf".into()
    }
}

fn opt_hz(w: Option<f64>) -> String {
    w.map_or("-".into(), |w| f(w / (2.0 * std::f64::consts::PI), 3))
}

fn dominant(m: &ModeReport) -> String {
    m.dominant
        .iter()
        .map(|(s, p)| format!("{s} {:.2}", p))
        .collect::<Vec<_>>()
        .join(", ")
}

fn table(ss: &SmallSignal) -> String {
    let mut s = String::new();
    s.push_str("PFC power loops (opened at the PI)\n");
    s.push_str(&format!(
        "{:<10} {:>10} {:>10} {:>12} {:>10} {:>10} {:>10} {:>10}\n",
        "pfc", "kp", "ki", "dc_gain", "gm_db", "pc_hz", "pm_deg", "gc_hz"
    ));
    for l in &ss.loops {
        s.push_str(&format!(
            "{:<10} {:>10} {:>10} {:>12} {:>10} {:>10} {:>10} {:>10}\n",
            l.pfc,
            f(l.kp, 5),
            f(l.ki, 4),
            f(l.plant_dc_gain, 2),
            f(l.margins.gain_margin_db, 2),
            opt_hz(l.margins.phase_crossover_rad_s),
            f(l.margins.phase_margin_deg, 2),
            opt_hz(l.margins.gain_crossover_rad_s)
        ));
        if let Some(m) = &l.input_node_mode {
            s.push_str(&format!(
                "  input-node mode: {} Hz, damping {} ({})\n",
                f(m.frequency_hz, 2),
                f(m.damping_ratio, 4),
                dominant(m)
            ));
        }
        s.push_str(&format!(
            "  against the measurement filter (kp {}, ki {}):\n  {:>10} {:>14} {:>14} {:>10} {:>10}\n",
            f(l.sweep_gains.0, 6),
            f(l.sweep_gains.1, 5),
            "tau_f_ms",
            "node_damping",
            "least_damping",
            "gm_db",
            "pm_deg"
        ));
        for p in &l.filter_sweep {
            s.push_str(&format!(
                "  {:>10} {:>14} {:>14} {:>10} {:>10}\n",
                f(p.tau_filter_s * 1e3, 2),
                f(p.node_damping_ratio, 4),
                f(p.least_damping_ratio, 4),
                f(p.margins.gain_margin_db, 2),
                f(p.margins.phase_margin_deg, 2)
            ));
        }
        if let Some((t, m)) = &l.tuning {
            s.push_str(&format!(
                "  tuned PI: kp {}, ki {} (settling {} s, overshoot {} % on the reduced plant; full loop: gm {} dB, pm {} deg)\n",
                f(t.kp, 6),
                f(t.ki, 5),
                f(t.settling_s, 3),
                f(t.overshoot * 100.0, 2),
                f(m.gain_margin_db, 2),
                f(m.phase_margin_deg, 2)
            ));
        }
    }
    s.push_str("\nModes (least damped first; one of each conjugate pair)\n");
    s.push_str(&format!(
        "{:>14} {:>14} {:>10} {:>9}  {}\n",
        "real_per_s", "imag_rad_s", "freq_hz", "damping", "dominant states"
    ));
    for m in &ss.modes {
        s.push_str(&format!(
            "{:>14} {:>14} {:>10} {:>9}  {}\n",
            f(m.real_per_s, 3),
            f(m.imag_rad_s, 3),
            f(m.frequency_hz, 3),
            f(m.damping_ratio, 4),
            dominant(m)
        ));
    }
    s
}

fn modes_csv(ss: &SmallSignal) -> String {
    let mut s =
        String::from("real_per_s,imag_rad_s,frequency_hz,damping_ratio,dominant_state,participation\n");
    for m in &ss.modes {
        let (d, p) = m.dominant.first().cloned().unwrap_or_default();
        s.push_str(&format!(
            "{},{},{},{},{},{}\n",
            m.real_per_s, m.imag_rad_s, m.frequency_hz, m.damping_ratio, d, p
        ));
    }
    s
}

fn loops_csv(ss: &SmallSignal) -> String {
    let mut s = String::from(
        "pfc,kp,ki,plant_dc_gain,gain_margin_db,phase_crossover_hz,phase_margin_deg,gain_crossover_hz\n",
    );
    let o = |w: Option<f64>| w.map_or(String::new(), |w| (w / (2.0 * std::f64::consts::PI)).to_string());
    let inf = |x: f64| {
        if x.is_finite() {
            x.to_string()
        } else {
            String::new()
        }
    };
    for l in &ss.loops {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            l.pfc,
            l.kp,
            l.ki,
            l.plant_dc_gain,
            inf(l.margins.gain_margin_db),
            o(l.margins.phase_crossover_rad_s),
            inf(l.margins.phase_margin_deg),
            o(l.margins.gain_crossover_rad_s)
        ));
    }
    s
}

fn summary_csv(ss: &SmallSignal) -> String {
    let least = ss.modes.first();
    format!(
        "states,modes,loops,least_damping_ratio,jacobian_fd_difference\n{},{},{},{},{}\n",
        ss.states.len(),
        ss.modes.len(),
        ss.loops.len(),
        least.map_or(String::new(), |m| m.damping_ratio.to_string()),
        ss.jacobian_fd_difference
    )
}
