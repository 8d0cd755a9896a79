//! The averaged model at the power flow: at rest there, its Jacobian exact, its errors named.

use hvdcflow::dynamics::AveragedModel;
use hvdcflow::{parse_case, Grid, Prepared, SolveOptions};

pub fn dcs3() -> Grid {
    parse_case(include_str!("../../data/cigre_dcs3.toml"), "cigre_dcs3.toml").unwrap()
}

/// The model of `grid` at its power flow.
pub fn model_of(grid: &Grid) -> AveragedModel {
    let mut prepared = Prepared::new(grid, &SolveOptions::default());
    let flows = prepared.solve().expect("the case solves").flows().clone();
    AveragedModel::new(grid, &flows).expect("the model builds")
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn the_power_flow_is_an_equilibrium() {
    // DCS3 as shipped (SPDC-1 in power control), blocked, and with the cable shunt: dx/dt = 0 at
    // the power flow to the solver's tolerance (the PFC's input node has the least capacitance,
    // so the mismatch shows most there).
    let shunt = parse_case(include_str!("../../data/cigre_dcs3_shunt.toml"), "shunt").unwrap();
    let blocked = dcs3()
        .edit(|g| g.pfcs[0].mode = hvdcflow::PfcMode::Blocked)
        .unwrap();
    for grid in [dcs3(), blocked, shunt] {
        let m = model_of(&grid);
        let mut dx = vec![1.0; m.len()];
        m.derivative(0.0, m.initial_state(), &mut dx);
        assert!(
            max_abs(&dx) <= 1e-9,
            "{}: |dx/dt| = {:e}",
            grid.name(),
            max_abs(&dx)
        );
        assert!(m.len() > 20, "{} states", m.len());
    }
}

#[test]
fn sections_and_shunt_keep_the_equilibrium() {
    // Three π-sections on every line with the cable shunt: the shunt stays at the line ends, as in
    // the static π model, so the power flow is still the equilibrium.
    let mut text = include_str!("../../data/cigre_dcs3_shunt.toml").to_string();
    for id in [
        "A1-C2", "A1-B1", "A1-B4", "C2-D1", "D1-E1", "B1-E1", "B1-B4s", "B2-B4",
    ] {
        text.push_str(&format!("\n[dynamics.line.\"{id}\"]\nsections = 3\n"));
    }
    let grid = parse_case(&text, "sections").unwrap();
    let m = model_of(&grid);
    let mut dx = vec![1.0; m.len()];
    m.derivative(0.0, m.initial_state(), &mut dx);
    assert!(max_abs(&dx) <= 1e-9, "|dx/dt| = {:e}", max_abs(&dx));
    assert!(m.state_names().iter().any(|n| n == "A1-C2.u2_pu"));
}

#[test]
fn the_jacobian_matches_central_differences() {
    let grid = dcs3();
    let m = model_of(&grid);
    // A point off the equilibrium, so that every nonlinearity has a slope.
    let x: Vec<f64> = m
        .initial_state()
        .iter()
        .enumerate()
        .map(|(k, v)| v + 1e-4 * ((k % 7) as f64 - 3.0))
        .collect();
    let worst = hvdcflow::dynamics::smallsignal::jacobian_fd_difference(&m, &x);
    // Two independent computations: dual numbers through the right-hand side, and central
    // differences of its f64 evaluation.
    assert!(worst < 1e-6, "largest relative difference {worst:e}");
}

#[test]
fn errors_name_the_element() {
    // A [dynamics] table for an element the case does not have.
    let text = format!(
        "{}\n[dynamics.bus.\"Bb-X\"]\nrating_mva = 100.0\n",
        include_str!("../../data/cigre_dcs3.toml")
    );
    let e = parse_case(&text, "x.toml").unwrap_err().to_string();
    assert!(e.contains("Bb-X") && e.contains("dynamics"), "{e}");
    // A bad value.
    let text = format!(
        "{}\n[dynamics.line.\"A1-C2\"]\nl_mh_per_km = -1.0\n",
        include_str!("../../data/cigre_dcs3.toml")
    );
    let e = parse_case(&text, "x.toml").unwrap_err().to_string();
    assert!(e.contains("A1-C2") && e.contains("l_mh_per_km"), "{e}");
    // An unknown control keyword.
    let text = format!(
        "{}\n[dynamics.bus.\"Bb-E1\"]\ncontrol = \"grid-forming\"\n",
        include_str!("../../data/cigre_dcs3.toml")
    );
    let e = parse_case(&text, "x.toml").unwrap_err().to_string();
    assert!(
        e.contains("Bb-E1") && e.contains("voltage, droop, power, none"),
        "{e}"
    );
    // A bus left without capacitance: a junction whose only line has none.
    let text = format!(
        "{}\n[dynamics.line.\"D1-E1\"]\nc_uf_per_km = 0.0\n[dynamics.line.\"B1-E1\"]\nc_uf_per_km = 0.0\n",
        include_str!("../../data/cigre_dcs3.toml")
    );
    let grid = parse_case(&text, "x.toml").unwrap();
    let mut prepared = Prepared::new(&grid, &SolveOptions::default());
    let flows = prepared.solve().unwrap().flows().clone();
    let e = AveragedModel::new(&grid, &flows).unwrap_err().to_string();
    assert!(e.contains("Bb-E1") && e.contains("capacitance"), "{e}");
    // A droop converter without a slope.
    let text = format!(
        "{}\n[dynamics.bus.\"Bb-E1\"]\ncontrol = \"droop\"\n",
        include_str!("../../data/cigre_dcs3.toml")
    );
    let e = parse_case(&text, "x.toml").map(|g| {
        let mut p = Prepared::new(&g, &SolveOptions::default());
        let f = p.solve().unwrap().flows().clone();
        AveragedModel::new(&g, &f).unwrap_err().to_string()
    });
    let e = e.unwrap();
    assert!(e.contains("Bb-E1") && e.contains("droop_pu"), "{e}");
}

#[test]
fn dynamics_tables_survive_to_toml() {
    let grid = dcs3();
    assert!(!grid.parts().dynamics.is_empty());
    let back = parse_case(&hvdcflow::to_toml(&grid), "written.toml").unwrap();
    assert_eq!(back, grid);
}

#[test]
fn cigre_b4_with_dc_dc_converters() {
    // The shipped case, with CIGRE's converter ratings in its [dynamics] tables: its power-mode
    // DC/DC converters become ratio lags in the model.
    let grid = parse_case(include_str!("../../data/cigre_b4.toml"), "cigre_b4.toml").unwrap();
    assert!(!grid.dcdcs().is_empty());
    let m = model_of(&grid);
    assert!(m.state_names().iter().any(|n| n == "Cd-B1.n"));
    let mut dx = vec![1.0; m.len()];
    m.derivative(0.0, m.initial_state(), &mut dx);
    assert!(max_abs(&dx) <= 1e-9, "|dx/dt| = {:e}", max_abs(&dx));
    let ss = hvdcflow::dynamics::smallsignal::analyse(&grid, &SolveOptions::default(), None).unwrap();
    assert!(ss.modes.iter().all(|m| m.real_per_s < 0.0));
    // A step of Bb-C2's infeed, re-dispatched: the end is the power flow of the changed grid, with
    // the DC/DC converters at its ratios (the slowest mode, Bm-B2's voltage control against the
    // DC/DC lags, decays at about 1.4/s: 4 s leave 2e-5 pu).
    let sc = hvdcflow::dynamics::Scenario::parse(
        "[simulation]\nt_end_s = 4.0\noutput_step_s = 0.01\natol = 1e-8\n\
         [[event]]\nt_s = 0.1\nkind = \"step\"\nset = { \"Bb-C2.p_mw\" = 300.0 }\n\
         [[event]]\nt_s = 0.1\nkind = \"dispatch\"\n",
        "b4.toml",
        &grid,
    )
    .unwrap();
    let sim = hvdcflow::dynamics::simulate(&grid, &sc, &SolveOptions::default(), &mut |_| {}).unwrap();
    let c2 = grid.bus_index("Bb-C2").unwrap();
    let end = grid
        .edit(|g| g.buses[c2.0].kind = hvdcflow::BusKind::P { p_mw: 300.0 })
        .unwrap();
    let pf = hvdcflow::solve(&end, &SolveOptions::default()).unwrap();
    let last = sim.rows.last().unwrap();
    for b in &pf.buses {
        let k = sim
            .columns
            .iter()
            .position(|c| *c == format!("{}.v_pu", b.id))
            .unwrap();
        assert!(
            (last[k] - b.v_pu).abs() <= 1e-4,
            "{}: {} vs {}",
            b.id,
            last[k],
            b.v_pu
        );
    }
}
