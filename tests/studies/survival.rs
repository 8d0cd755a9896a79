//! Issue 11, item 3: every study keeps every field of the case. Each study rebuilds or edits the
//! grid (an outage, a candidate PFC, a swept mode, a time-series step); the case
//! `tests/golden/cases/dcs3_limits.toml` has a `[grid]` voltage band (`v_max_pu = 1.005`), a
//! DC/DC converter rated below its flow (`DX`, 50 MW through a 40 MW rating) and a PFC held at its
//! converter rating (`SPDC-1`, `rating_mw = 0.4`). Each test compares the study with a direct
//! solve of the same operating point: the band, the DC/DC and the PFC limit must survive. Before
//! the architecture step the band was lost by `contingency`, `place`'s candidates and the time
//! series' outages, and `sweep` and `timeseries` ignored the rating.

use crate::common::*;
use hvdcflow::studies::{candidate_grid, contingency, sweep, ContingencyOptions, SweepQuantity, SweepSpec};
use hvdcflow::timeseries::{run, Profile, TimeSeriesOptions};
use hvdcflow::{load_case, Grid, Limit, PowerFlow, SolveOptions};

const CASE: &str = "tests/golden/cases/dcs3_limits.toml";

fn case() -> Grid {
    load_case(path(CASE)).expect("the limits case loads")
}

/// The ids of the violations of a power flow, sorted.
fn violated(pf: &PowerFlow) -> Vec<String> {
    let mut v: Vec<String> = pf
        .violations
        .iter()
        .map(|v| format!("{} {} {}", v.element, v.id, v.quantity))
        .collect();
    v.sort();
    v
}

#[test]
fn the_case_has_a_band_violation_a_dcdc_violation_and_a_held_pfc() {
    let pf = solve_checked(&case());
    assert_eq!(violated(&pf), ["bus Bb-D1 v_pu", "dcdc DX p_mw"]);
    let p = pf.pfc("SPDC-1").unwrap();
    assert_eq!((p.target_met, p.at_limit), (Some(false), Some(Limit::Rating)));
}

#[test]
fn contingency_keeps_the_grid_voltage_band_through_the_binary() {
    // The reproducer of the issue: DCS3 with v_max_pu = 1.005 in [grid], line A1-B1 out: the
    // screen reported 0 violations; solved directly the outage lists 3.
    let out = crate::common::cli::run(&[
        "contingency",
        "tests/golden/cases/dcs3_band.toml",
        "--format",
        "json",
    ]);
    let doc = crate::common::json::json(&out);
    let case = doc["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["outage"]["id"] == "A1-B1")
        .expect("A1-B1 is an outage of the screen");
    let grid = load_case(path("tests/golden/cases/dcs3_band.toml")).unwrap();
    let direct = grid
        .edit(|g| {
            g.lines
                .iter_mut()
                .filter(|l| l.id == "A1-B1")
                .for_each(|l| l.in_service = false)
        })
        .unwrap()
        .solve(&SolveOptions::default())
        .unwrap();
    assert_eq!(
        violated(&direct),
        ["bus Bb-C2 v_pu", "bus Bb-D1 v_pu", "bus Bb-E1 v_pu"]
    );
    assert_eq!(case["controlling"]["violations"], 3);
}

#[test]
fn contingency_keeps_the_band_the_dcdc_and_the_pfc_rating() {
    let grid = case();
    let r = contingency(&grid, &ContingencyOptions::default(), &SolveOptions::default());
    let base = solve_checked(&grid);
    assert_eq!(r.base.violations, Some(base.violations.len()));
    for c in &r.cases {
        let direct = grid
            .edit(|g| {
                g.lines
                    .iter_mut()
                    .filter(|l| l.id == c.outage.id())
                    .for_each(|l| l.in_service = false)
            })
            .ok()
            .and_then(|g| g.solve(&SolveOptions::default()).ok());
        if let (Some(pf), true, true) = (
            direct,
            c.controlling.converged,
            c.controlling.fallbacks.is_empty(),
        ) {
            assert_eq!(
                c.controlling.violations,
                Some(pf.violations.len()),
                "outage {}: {:?}",
                c.outage.id(),
                violated(&pf)
            );
            // The DC/DC converter's rating survives every outage that leaves it in service.
            assert!(
                violated(&pf).iter().any(|v| v == "dcdc DX p_mw"),
                "outage {}",
                c.outage.id()
            );
        }
    }
}

#[test]
fn sweep_keeps_the_band_the_dcdc_and_holds_the_pfc_at_its_rating() {
    let grid = case();
    let spec = SweepSpec {
        pfc: "SPDC-1".into(),
        quantity: SweepQuantity::PPu,
        from: 0.3,
        to: 0.6,
        steps: 4,
    };
    let s = sweep(&grid, &spec, &SolveOptions::default()).unwrap();
    for p in &s.points {
        let direct = grid
            .with_override(&format!("SPDC-1=p_pu:{}", p.value).parse().unwrap())
            .unwrap()
            .solve(&SolveOptions::default())
            .unwrap();
        let d = direct.pfc("SPDC-1").unwrap();
        assert!(p.converged, "point {}", p.value);
        assert_eq!(p.violations, Some(direct.violations.len()), "point {}", p.value);
        assert_eq!(
            (p.target_met, p.at_limit),
            (d.target_met, d.at_limit),
            "point {}",
            p.value
        );
        assert!((p.n_h.unwrap() - d.n_h).abs() < 1e-12, "point {}", p.value);
    }
    // 0.5 pu needs more than the 0.4 MW rating (the case's own point): held there.
    let at = s.points.iter().find(|p| (p.value - 0.5).abs() < 1e-12).unwrap();
    assert_eq!((at.target_met, at.at_limit), (Some(false), Some(Limit::Rating)));
    assert!((at.converter_mw.unwrap() - 0.4).abs() < 1e-5);
}

#[test]
fn place_candidates_keep_the_band_and_the_dcdc() {
    let grid = case();
    let (g, _, _) = candidate_grid(&grid, "A1-C2", "Bb-C2", 100.0).unwrap();
    assert_eq!(g.voltage_limits(), grid.voltage_limits());
    assert_eq!(g.dcdcs(), grid.dcdcs());
    assert_eq!(g.pfc_index("SPDC-1").map(|k| g.pfc(k).rating_mw), Some(Some(0.4)));
    // place's base state is the solved case, held PFC and DC/DC included.
    let r = hvdcflow::place(
        &grid,
        &hvdcflow::PlaceOptions::default(),
        &SolveOptions::default(),
    )
    .unwrap();
    let base = solve_checked(&grid);
    assert!((r.losses_mw - base.losses_mw).abs() < 1e-9);
}

#[test]
fn timeseries_keeps_the_band_with_outages_and_holds_the_pfc_at_its_rating() {
    let grid = case();
    // Step 1 takes A1-B1 out (a rebuilt problem), step 2 moves the PFC target.
    let text = "step,A1-B1.in_service,SPDC-1.p_target_pu\n0,1,0.5\n1,0,0.5\n2,1,0.3\n";
    let profile = Profile::parse(text, "limits.csv", &grid).unwrap();
    let steps = run(&grid, &profile, &TimeSeriesOptions::default()).unwrap();
    let points = [(true, 0.5), (false, 0.5), (true, 0.3)];
    for (k, (&(line_on, target), s)) in points.iter().zip(&steps).enumerate() {
        let g = grid
            .edit(|g| {
                g.lines
                    .iter_mut()
                    .filter(|l| l.id == "A1-B1")
                    .for_each(|l| l.in_service = line_on);
                if let hvdcflow::PfcMode::Power { p_target_mw } = &mut g.pfcs[0].mode {
                    *p_target_mw = target * 500.0;
                }
            })
            .unwrap();
        let pf = g.solve(&SolveOptions::default()).unwrap();
        let st = s
            .state
            .as_ref()
            .unwrap_or_else(|| panic!("step {k}: {:?}", s.error));
        assert_eq!(
            st.violations,
            pf.violations.len(),
            "step {k}: {:?}",
            violated(&pf)
        );
        assert_eq!(st.pfc_target_met[0], pf.pfcs[0].target_met, "step {k}");
        assert!((st.pfc_n_h[0] - pf.pfcs[0].n_h).abs() < 1e-12, "step {k}");
    }
    assert_eq!(steps[0].state.as_ref().unwrap().pfc_target_met[0], Some(false));
}
