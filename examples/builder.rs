//! Build a small grid in code (no case file), put a PFC in power mode, solve, and read the results
//! by element id. Run with `cargo run --example builder`; `cargo test` runs it too.

use hvdcflow::{Configuration, GridBuilder, SolveOptions};

/// Builds the example grid, solves it and returns the report text.
fn run() -> Result<String, Box<dyn std::error::Error>> {
    // A ±400 kV triangle on 500 MW / 800 kV bases: the slack feeds two loads; a PFC at bus B pushes
    // 300 MW through the line from A, measured where it arrives at Bs.
    let grid = GridBuilder::new("triangle with a PFC", 500.0, 800.0, Configuration::Bipolar)
        .slack("S", 1.0)
        .p_bus("A", -100.0)
        .p_bus("B", -500.0)
        .p_bus("Bs", 0.0)
        .line_per_km("S-A", "S", "A", 0.0114, 200.0, 1)
        .line_per_km("S-B", "S", "B", 0.0114, 300.0, 1)
        .line_per_km("A-Bs", "A", "Bs", 0.0095, 150.0, 1)
        .pfc_power("PFC-1", "B", "Bs", "A-Bs", "Bs", 300.0)
        .build()?;
    let pf = grid.solve(&SolveOptions::default())?;
    let pfc = pf.pfc("PFC-1").ok_or("missing PFC")?;
    let line = pf.line("A-Bs").ok_or("missing line")?;
    let mut out = String::new();
    for b in &pf.buses {
        out += &format!("{:3} {:9.6} pu {:9.3} MW\n", b.id, b.v_pu, b.p_mw);
    }
    out += &format!(
        "A-Bs delivers {:.3} MW into Bs; PFC-1 n_H = {:.6}, dV = {:.3} kV, converter {:.3} MW\n",
        -line.p_to_mw, pfc.n_h, pfc.dv_kv, pfc.converter_mw
    );
    out += &format!("losses {:.4} MW in {} iterations\n", pf.losses_mw, pf.iterations);
    Ok(out)
}

fn main() {
    match run() {
        Ok(text) => print!("{text}"),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn example_runs_and_meets_its_target() {
        let text = super::run().unwrap();
        assert!(text.contains("A-Bs delivers 300.000 MW into Bs"), "{text}");
    }
}
