//! `hvdcflow simulate`: the averaged model through a scenario; CSV (or JSON) time series, and SVG
//! plots with `--plot-dir`.

use hvdcflow::dynamics::{plot, simulate, DynamicsError, Scenario, Simulation};
use hvdcflow::{load_case, SolveOptions};

use crate::args::{Simulate, SimulateFormat};
use crate::exit::{Failure, Kind, Outcome};
use crate::output::{case_name, shown, write_dir, Sink};

pub fn run(a: &Simulate, sink: &Sink) -> Result<Outcome, Failure> {
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let scenario = Scenario::load(&a.scenario, &grid).map_err(Failure::invalid)?;
    let total_ms = (scenario.t_end_s * 1000.0).round() as usize;
    let bar = crate::progress::bar(total_ms, a.quiet, "ms simulated");
    let result = simulate(&grid, &scenario, &SolveOptions::default(), &mut |t| {
        bar.set_position((t * 1000.0).round() as u64)
    });
    bar.finish_and_clear();
    let sim = result.map_err(|e| match e {
        DynamicsError::Unsupported { .. } | DynamicsError::Scenario { .. } => Failure::invalid(e),
        _ => Failure::new(Kind::SolveFailed, format!("{}: {e}", case_name(&a.case))),
    })?;
    if let Some(dir) = &a.plot_dir {
        let written = plot::write_plots(&sim, &grid, dir).map_err(|e| Failure::new(Kind::Unwritable, e))?;
        sink.info(&format!("wrote {} plots to {}", written.len(), shown(dir)));
    }
    let csv = sim.to_csv();
    if let Some(dir) = &a.output_dir {
        write_dir(
            dir,
            &[
                ("simulation.csv", csv.as_str()),
                ("events.csv", events_csv(&sim).as_str()),
            ],
        )
        .map_err(|e| e.failure(dir, None))?;
        sink.info(&format!("wrote simulation.csv and events.csv to {}", shown(dir)));
    }
    sink.info(&format!(
        "{}: simulated {} s in {} integrator steps, {} samples, {} events",
        case_name(&a.case),
        scenario.t_end_s,
        sim.steps,
        sim.t_s.len(),
        sim.log.len()
    ));
    if a.output_dir.is_none() || a.output.is_some() || a.format.is_some() {
        match a.format.unwrap_or(SimulateFormat::Csv) {
            SimulateFormat::Csv => sink.emit(&csv)?,
            SimulateFormat::Json => sink.emit(&json(&sim))?,
        }
    }
    Ok(Outcome::Done)
}

/// `t_s,event`, one row per logged event.
fn events_csv(sim: &Simulation) -> String {
    let mut s = String::from("t_s,event\n");
    for (t, e) in &sim.log {
        s.push_str(&format!("{t},\"{}\"\n", e.replace('"', "\"\"")));
    }
    s
}

/// `{"columns": [...], "t_s": [...], "data": [[...]], "events": [{"t_s", "event"}], "exit_status": 0}`.
fn json(sim: &Simulation) -> String {
    let num = |x: f64| {
        if x.is_finite() {
            serde_json::Value::from(x)
        } else {
            serde_json::Value::Null
        }
    };
    let doc = serde_json::json!({
        "columns": sim.columns,
        "t_s": sim.t_s,
        "data": sim.rows.iter().map(|r| r.iter().map(|&x| num(x)).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "events": sim.log.iter().map(|(t, e)| serde_json::json!({"t_s": t, "event": e})).collect::<Vec<_>>(),
        "steps": sim.steps,
        "exit_status": 0,
    });
    let mut s = doc.to_string();
    s.push('\n');
    s
}
