//! The paper's Section V scenarios, with slack: the steady state before each event is the power
//! flow, the step settles as specified and ends at the power flow of the new set-point, the wind
//! drop stays stable and returns the line to its set-point after the re-dispatch.

use hvdcflow::dynamics::{simulate, Scenario, Simulation};
use hvdcflow::{parse_case, solve, Grid, PfcOverride, SolveOptions};

use crate::model::dcs3;

/// A shipped scenario with its events `shift_s` earlier and its end at `t_end_s` (the paper's
/// scenarios idle for 3–5 s before their first event; the tests run in debug builds).
fn shifted(text: &str, shift_s: f64, t_end_s: f64) -> String {
    let mut out = String::new();
    for line in text.lines() {
        if let Some(t) = line.strip_prefix("t_s = ") {
            let t: f64 = t.trim().parse().unwrap();
            out.push_str(&format!("t_s = {}\n", t - shift_s));
        } else if line.starts_with("t_end_s = ") {
            out.push_str(&format!("t_end_s = {t_end_s}\n"));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

fn run(grid: &Grid, scenario: &str) -> Simulation {
    let sc = Scenario::parse(scenario, "scenario.toml", grid).expect("scenario parses");
    simulate(grid, &sc, &SolveOptions::default(), &mut |_| {}).expect("simulates")
}

/// The sample at time `t` (the first at or after it).
fn at(sim: &Simulation, column: &str, t: f64) -> f64 {
    let k = sim.t_s.iter().position(|&s| s >= t - 1e-12).expect("sample");
    sim.column(column).expect("column")[k]
}

/// Power received at Bb-B4s from the controlled line, pu.
fn line_pu(sim: &Simulation, t: f64) -> f64 {
    -at(sim, "B1-B4s.p_to_mw", t) / 500.0
}

#[test]
fn pfc_step_settles_and_ends_at_the_new_power_flow() {
    let grid = dcs3();
    // The shipped scenario, its dispatch moved from 5 s to 0.5 s and its end from 10 s to 2.5 s.
    let sim = run(
        &grid,
        &shifted(include_str!("../../data/cigre_dcs3_pfc_step.toml"), 4.5, 2.5),
    );
    assert!(sim.initial_derivative <= 1e-9);
    // Before the event: the power flow (Table III) to 1e-6 pu.
    let pf = solve(&grid, &SolveOptions::default()).unwrap();
    for b in &pf.buses {
        let v = at(&sim, &format!("{}.v_pu", b.id), 0.49);
        assert!((v - b.v_pu).abs() <= 1e-6, "{}: {v} vs {}", b.id, b.v_pu);
    }
    assert!((line_pu(&sim, 0.49) - 0.5).abs() <= 1e-6);
    // After the 0.5 → 0.4 pu dispatch: within ±2 % of 0.4 pu within 1 s, and from then on.
    let p = sim.column("B1-B4s.p_to_mw").unwrap();
    let settled = sim
        .t_s
        .iter()
        .zip(&p)
        .filter(|(t, _)| **t >= 0.5)
        .rev()
        .find(|(_, p)| ((-**p / 500.0) - 0.4).abs() > 0.02 * 0.4)
        .map_or(0.5, |(t, _)| *t);
    assert!(settled - 0.5 <= 1.0, "last outside the 2 % band at {settled} s");
    assert!(
        settled - 0.5 > 0.05,
        "the line cannot follow at once ({settled} s)"
    );
    // The end: the power flow with SPDC-1 at 0.4 pu (≤ 1e-4 pu), n_H included.
    let target = grid
        .with_override(&"SPDC-1=p_pu:0.4".parse::<PfcOverride>().unwrap())
        .unwrap();
    let pf = solve(&target, &SolveOptions::default()).unwrap();
    for b in &pf.buses {
        let v = at(&sim, &format!("{}.v_pu", b.id), 2.5);
        assert!((v - b.v_pu).abs() <= 1e-4, "{}: {v} vs {}", b.id, b.v_pu);
    }
    assert!((line_pu(&sim, 2.5) - 0.4).abs() <= 1e-4);
    let n = at(&sim, "SPDC-1.n_h", 2.5);
    assert!(
        (n - pf.pfcs[0].n_h).abs() <= 1e-5,
        "n_H {n} vs {}",
        pf.pfcs[0].n_h
    );
}

#[test]
fn wind_drop_is_stable_and_the_line_returns_to_its_set_point() {
    let grid = dcs3();
    // The shipped scenario 2.5 s earlier (the drop at 0.5 s, the re-dispatch at 2.5 s), to 5 s.
    let sim = run(
        &grid,
        &shifted(include_str!("../../data/cigre_dcs3_wind_drop.toml"), 2.5, 5.0),
    );
    assert!((line_pu(&sim, 0.49) - 0.5).abs() <= 1e-6);
    // The drop lowers the line's power (the PFC droop follows the falling voltage) ...
    let dip = (500..2500)
        .map(|k| line_pu(&sim, k as f64 * 1e-3))
        .fold(f64::INFINITY, f64::min);
    assert!(dip < 0.49, "the line should dip, min {dip}");
    // ... the VSCs pick up the deficit, the voltages stay in a narrow band ...
    for b in ["Bb-A1", "Bb-B1", "Bb-B2"] {
        let v = sim.column(&format!("{b}.v_pu")).unwrap();
        let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(*x), h.max(*x))
        });
        assert!(lo > 0.97 && hi < 1.03, "{b}: {lo}..{hi}");
    }
    // ... and after the re-dispatch the line is back at 0.5 pu, the state the power flow of the
    // grid with Bb-D1 at 1.0 pu.
    assert!((line_pu(&sim, 5.0) - 0.5).abs() <= 1e-4);
    let after = grid
        .edit(|g| g.buses[6].kind = hvdcflow::BusKind::P { p_mw: 500.0 })
        .unwrap();
    assert_eq!(after.buses()[6].id, "Bb-D1");
    let pf = solve(&after, &SolveOptions::default()).unwrap();
    for b in &pf.buses {
        let v = at(&sim, &format!("{}.v_pu", b.id), 5.0);
        assert!((v - b.v_pu).abs() <= 1e-4, "{}: {v} vs {}", b.id, b.v_pu);
        let p = at(&sim, &format!("{}.p_mw", b.id), 5.0);
        assert!((p - b.p_mw).abs() <= 0.05, "{}: {p} MW vs {} MW", b.id, b.p_mw);
    }
}

#[test]
fn methods_agree() {
    // The same scenario with the three integrators: the same trajectory to the tolerances'
    // order (1e-4 pu on the line power).
    let grid = dcs3();
    let base = shifted(include_str!("../../data/cigre_dcs3_pfc_step.toml"), 4.9, 1.1);
    let sims: Vec<Simulation> = ["bdf", "tr-bdf2", "esdirk34"]
        .iter()
        .map(|m| {
            run(
                &grid,
                &base.replace("method = \"bdf\"", &format!("method = \"{m}\"")),
            )
        })
        .collect();
    for t in [0.16, 0.2, 0.3, 0.6, 1.1] {
        let p: Vec<f64> = sims.iter().map(|s| line_pu(s, t)).collect();
        assert!(
            (p[0] - p[1]).abs() < 1e-4 && (p[0] - p[2]).abs() < 1e-4,
            "t = {t}: {p:?}"
        );
    }
}

#[test]
fn trip_ramp_and_mode_events() {
    let grid = dcs3();
    let sim = run(
        &grid,
        "[simulation]\nt_end_s = 4.0\noutput_step_s = 0.01\natol = 1e-7\n\
         [[event]]\nt_s = 0.5\nkind = \"ramp\"\nduration_s = 0.5\nset = { \"Bb-C2.p_mw\" = 400.0 }\n\
         [[event]]\nt_s = 1.5\nkind = \"trip\"\nline = \"A1-B1\"\n\
         [[event]]\nt_s = 2.0\nkind = \"mode\"\npfc = \"SPDC-1\"\nmode = \"blocked\"\n\
         [[event]]\nt_s = 2.5\nkind = \"dispatch\"\n",
    );
    // The ramp: Bb-C2's power moves linearly (through its 50 ms lag) from 450 to 400 MW.
    let mid = at(&sim, "Bb-C2.p_mw", 0.75);
    assert!(mid > 415.0 && mid < 440.0, "{mid}");
    assert!((at(&sim, "Bb-C2.p_mw", 1.4) - 400.0).abs() < 0.1);
    // The trip: the line carries nothing.
    assert_eq!(at(&sim, "A1-B1.p_from_mw", 1.6), 0.0);
    // Blocked: n_H = 0; after the dispatch the grid settles at the power flow of the blocked,
    // tripped grid.
    assert!(at(&sim, "SPDC-1.n_h", 2.1).abs() < 1e-9, "n_H through the delay");
    let end = grid
        .edit(|g| {
            g.lines[1].in_service = false;
            g.pfcs[0].mode = hvdcflow::PfcMode::Blocked;
            g.pfcs[0].n_h = 0.0;
            g.buses[5].kind = hvdcflow::BusKind::P { p_mw: 400.0 };
        })
        .unwrap();
    assert_eq!(end.lines()[1].id, "A1-B1");
    let pf = solve(&end, &SolveOptions::default()).unwrap();
    for b in &pf.buses {
        let v = at(&sim, &format!("{}.v_pu", b.id), 4.0);
        assert!((v - b.v_pu).abs() <= 1e-4, "{}: {v} vs {}", b.id, b.v_pu);
    }
}

#[test]
fn scenario_errors_name_what_is_wrong() {
    let grid = dcs3();
    let cases = [
        ("[simulation]\nt_end_s = -1.0\n", "t_end_s"),
        ("[simulation]\nt_end_s = 1.0\nmethod = \"euler\"\n", "euler"),
        ("[simulation]\nt_end_s = 1.0\n[[event]]\nt_s = 0.5\nkind = \"step\"\nset = { \"Bb-Q.p_mw\" = 1.0 }\n", "Bb-Q"),
        ("[simulation]\nt_end_s = 1.0\n[[event]]\nt_s = 0.5\nkind = \"boom\"\n", "boom"),
        ("[simulation]\nt_end_s = 1.0\n[[event]]\nt_s = 0.5\nkind = \"trip\"\nline = \"X\"\n", "unknown line"),
        ("[simulation]\nt_end_s = 1.0\nfoo = 1\n", "foo"),
        ("[simulation]\nt_end_s = 1.0\n[[event]]\nt_s = 0.5\nkind = \"ramp\"\nset = { \"Bb-C2.p_mw\" = 1.0 }\n", "duration_s"),
    ];
    for (text, needle) in cases {
        let e = Scenario::parse(text, "bad.toml", &grid).unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains(needle), "{needle}: {e}");
    }
    // A step on a junction (no converter) is refused when the simulation applies it.
    let sc = Scenario::parse(
        "[simulation]\nt_end_s = 1.0\n[[event]]\nt_s = 0.5\nkind = \"step\"\nset = { \"Bb-E1.p_mw\" = 10.0 }\n",
        "junction.toml",
        &grid,
    )
    .unwrap();
    let e = simulate(&grid, &sc, &SolveOptions::default(), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("Bb-E1") && e.contains("converter"), "{e}");
    let _ = parse_case;
}
