//! `place` on the base case's factorization (issue 11, item 4), against what it replaces: every
//! candidate's `∂P/∂n_H`, linear loss change and linear change of the worst line's loading
//! against central differences of full solves of the candidate's own grid ([`candidate_grid`]
//! with its PFC fixed at `n_H = ±h`), and every note against that grid's own validation; on the
//! shipped CIGRE cases, variants of them, generated overlay grids and random grids; the progress
//! callback; and a large generated grid.
//!
//! # Tolerances
//!
//! The re-solves use a mismatch tolerance of 1e-12 pu and `h = 1e-5`. The central difference's
//! truncation error is `P'''·h²/6`: `P(n)` is a smooth rational function of `1 + n` whose third
//! derivative is within a few times its first on these grids, so about 1e-10 relative. Its
//! round-off is the solved flow's error (≲ 1e-12 pu, i.e. 5e-10 MW on a 500 MW base) over `2h`,
//! ≲ 3e-5 MW per unit of `n_H` against `|∂P/∂n_H|` of 3e4–1e6 MW: ≲ 1e-9 relative. So `∂P/∂n_H`
//! must agree to 1e-7 relative, a margin of 100 over both.
//!
//! The linear changes of the losses (MW) and of the worst line's loading (% points) are compared
//! as `df/dn_H · n_H`. Their relative truncation error is as small, but each re-solved value
//! (losses ≲ 100 MW, loading ≲ 100 %) carries a noise of up to ~1e-12 of itself from the solve's
//! stopping point (measured: 3e-11 % on a 98 % loading), ≲ 1e-10 / 2h = 5e-6 per unit of `n_H`
//! in the difference; it dominates where the change itself vanishes (a loop flow at its loss
//! minimum, a far-away worst line). Hence 1e-6 relative plus 1e-4 · |n_H| absolute (a margin of
//! 20 over that noise).
use std::sync::atomic::{AtomicUsize, Ordering};

use hvdcflow::studies::place::{candidate_grid, place, place_with_progress, Candidate, PlaceOptions};
use hvdcflow::{
    generate, load_case, parse_case, DcdcMode, GenerateOptions, Grid, PfcOverride, PfcSetting, SolveOptions,
};
use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::TestRunner;

use crate::common::gen::{build, grid_spec};
use crate::common::{dcs3, dcs3_text, path, with};

/// The step of the central differences.
const H: f64 = 1e-5;
/// Relative tolerance of `∂P/∂n_H`.
const TOL_DP: f64 = 1e-7;
/// Relative tolerance of the linear changes of the losses and of the worst line's loading.
const TOL_F: f64 = 1e-6;
/// Their absolute tolerance per unit of `n_H` (MW, % points).
const NOISE_F: f64 = 1e-4;

fn tight() -> SolveOptions {
    SolveOptions {
        tolerance_pu: 1e-12,
        ..SolveOptions::default()
    }
}

fn b4() -> Grid {
    load_case(path("data/cigre_b4.toml")).expect("shipped case loads")
}

/// The candidate's own grid with its PFC fixed at `n`, solved: the power out of the line into the
/// new bus (MW), the losses (MW) and the loading of `worst` (%).
fn fixed(g: &Grid, pfc: &str, c: &Candidate, worst: Option<&str>, n: f64) -> (f64, f64, Option<f64>) {
    let g = g
        .with_override(&PfcOverride {
            id: pfc.into(),
            setting: PfcSetting::FixedNh(n),
        })
        .unwrap_or_else(|e| panic!("{} at {}: {e}", c.line, c.end));
    let pf = g
        .solve(&tight())
        .unwrap_or_else(|e| panic!("{} at {} fixed at {n}: {e}", c.line, c.end));
    let l = pf.line(&c.line).unwrap();
    let p = if l.from == c.new_bus {
        -l.p_from_mw
    } else {
        -l.p_to_mw
    };
    (
        p,
        pf.losses_mw,
        worst.and_then(|w| pf.line(w).unwrap().loading_percent),
    )
}

/// Every candidate of `place` on `grid`: an estimate agrees with the central differences of its
/// grid's re-solves, a note is that grid's validation message. Returns (estimates, notes).
fn check_against_resolves(grid: &Grid, what: &str) -> (usize, usize) {
    let r = place(grid, &PlaceOptions::default(), &SolveOptions::default()).unwrap();
    let worst = r.worst_line.as_deref();
    let (mut estimates, mut notes) = (0, 0);
    for c in &r.candidates {
        let exact = candidate_grid(grid, &c.line, &c.end, c.p_line_mw);
        let Some(n_h) = c.n_h else {
            let note = c
                .note
                .as_deref()
                .expect("a candidate without estimate has a note");
            let err = exact
                .err()
                .unwrap_or_else(|| panic!("{what}: {} at {}: grid validates, note {note:?}", c.line, c.end));
            assert_eq!(err.to_string(), note, "{what}: {} at {}", c.line, c.end);
            notes += 1;
            continue;
        };
        let (g, pfc, new_bus) =
            exact.unwrap_or_else(|e| panic!("{what}: {} at {}: estimate, but {e}", c.line, c.end));
        assert_eq!(new_bus, c.new_bus);
        let (pp, lp, wp) = fixed(&g, &pfc, c, worst, H);
        let (pm, lm, wm) = fixed(&g, &pfc, c, worst, -H);
        let dp_fd = (pp - pm) / (2.0 * H);
        let dp = c.dp_dn_mw.unwrap();
        assert!(
            (dp - dp_fd).abs() <= TOL_DP * dp_fd.abs(),
            "{what}: {} at {}: dP/dn_H {dp} MW, re-solves {dp_fd} MW",
            c.line,
            c.end
        );
        // A shift D needs n_H = D / (dP/dn_H); the losses change by dloss/dn_H · n_H.
        let dl_fd = (lp - lm) / (2.0 * H) * n_h;
        let dl = c.d_losses_mw.unwrap();
        assert!(
            (dl - dl_fd).abs() <= TOL_F * dl_fd.abs() + NOISE_F * n_h.abs(),
            "{what}: {} at {}: d losses {dl} MW, re-solves {dl_fd} MW",
            c.line,
            c.end
        );
        if let (Some(wp), Some(wm)) = (wp, wm) {
            let dw_fd = (wp - wm) / (2.0 * H) * n_h;
            let dw = c.d_worst_loading_percent.unwrap();
            assert!(
                (dw - dw_fd).abs() <= TOL_F * dw_fd.abs() + NOISE_F * n_h.abs(),
                "{what}: {} at {}: d worst {dw} %, re-solves {dw_fd} %",
                c.line,
                c.end
            );
        }
        estimates += 1;
    }
    (estimates, notes)
}

#[test]
fn place_matches_resolves_on_the_cigre_cases() {
    let (e, n) = check_against_resolves(&dcs3(), "DCS3");
    assert_eq!((e, n), (10, 6));
    let (e, n) = check_against_resolves(&b4(), "B4");
    assert_eq!((e, n), (6, 20));
    // SPDC-1 fixed: a known ratio ties Bb-B4 to Bb-B4s, so B1-B4s is no longer cut off.
    let (e, _) = check_against_resolves(&with(&dcs3(), "SPDC-1=n_h:0.001"), "DCS3 fixed");
    assert!(e > 6, "{e}");
    // The DC/DC converters of B4 at a fixed ratio: known ties, so fewer floating sections.
    let fixed_dcdc = b4()
        .edit(|g| g.dcdcs.iter_mut().for_each(|d| d.mode = DcdcMode::Fixed))
        .unwrap();
    let (e, _) = check_against_resolves(&fixed_dcdc, "B4 fixed DC/DC");
    assert!(e > 6, "{e}");
}

#[test]
fn place_matches_resolves_on_generated_grids() {
    // Without PFCs the Jacobian is factored as the symmetric LDLᵀ of its row-scaled form; with
    // them (ratio unknowns) as a sparse LU.
    for (buses, seed, pfcs) in [(60, 5, 0), (40, 1, 1), (90, 2, 3)] {
        let grid = generate(&GenerateOptions::new(buses, seed).with_pfcs(pfcs)).unwrap();
        let (e, _) = check_against_resolves(&grid, &format!("generated {buses}/{seed}"));
        assert!(e >= grid.lines().len(), "{buses}: {e} estimates");
    }
}

#[test]
fn place_matches_resolves_on_random_grids() {
    // A fixed sequence of the property tests' random grids (1–3 islands, slack or droop
    // references, 0–3 PFCs blocked, fixed or in power mode, either orientation).
    let mut runner = TestRunner::deterministic();
    let (mut estimates, mut notes) = (0, 0);
    for k in 0..24 {
        let spec = grid_spec().new_tree(&mut runner).unwrap().current();
        let grid = build(&spec);
        let (e, n) = check_against_resolves(&grid, &format!("random grid {k}"));
        estimates += e;
        notes += n;
    }
    assert!(
        estimates > 100 && notes > 20,
        "{estimates} estimates, {notes} notes"
    );
}

#[test]
fn place_notes_a_line_controlled_twice() {
    // A line from Bb-B4s to Bb-B2 closes a loop around SPDC-1: B1-B4s is no bridge, and a
    // candidate on it would be a second PFC controlling it.
    let text = dcs3_text()
        + "\n[[line]]\nid = \"B4s-B2\"\nfrom = \"Bb-B4s\"\nto = \"Bb-B2\"\nkind = \"cable\"\n\
           length_km = 200.0\nr_ohm_per_km = 0.0095\ncircuits = 1\nrated_current_ka = 2.265\n";
    let grid = parse_case(&text, "dcs3 loop").unwrap();
    let r = place(&grid, &PlaceOptions::default(), &SolveOptions::default()).unwrap();
    let twice: Vec<&Candidate> = r.candidates.iter().filter(|c| c.line == "B1-B4s").collect();
    assert_eq!(twice.len(), 2);
    for c in twice {
        let note = c.note.as_deref().unwrap();
        assert!(note.contains("already controlled by pfc \"SPDC-1\""), "{note}");
    }
    check_against_resolves(&grid, "DCS3 with a loop");
}

#[test]
fn place_with_a_converter_held_at_a_limit_takes_the_exact_path() {
    // SPDC-1's target needs more than its n_h_max: the base holds it at the limit, and every
    // candidate's own grid (SPDC-1 in power mode) does not solve, as before.
    let grid = load_case(path("tests/golden/cases/dcs3_nhmax_small.toml")).unwrap();
    let r = place(&grid, &PlaceOptions::default(), &SolveOptions::default()).unwrap();
    assert_eq!(r.candidates.len(), 16);
    for c in &r.candidates {
        let note = c.note.as_deref().unwrap();
        let exact = candidate_grid(&grid, &c.line, &c.end, c.p_line_mw);
        match exact {
            Err(e) => assert_eq!(e.to_string(), note),
            Ok(_) => assert!(
                note.starts_with("the candidate's base state does not solve: "),
                "{note}"
            ),
        }
    }
}

#[test]
fn place_reports_progress() {
    let grid = generate(&GenerateOptions::new(120, 4).with_pfcs(2)).unwrap();
    let (calls, last) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let r = place_with_progress(
        &grid,
        &PlaceOptions::default(),
        &SolveOptions::default(),
        &|done| {
            assert!(done >= last.load(Ordering::Relaxed), "progress went back");
            last.store(done, Ordering::Relaxed);
            calls.fetch_add(1, Ordering::Relaxed);
        },
    )
    .unwrap();
    assert_eq!(last.load(Ordering::Relaxed), r.candidates.len());
    assert!(calls.load(Ordering::Relaxed) > 2);
    // The same report as without a callback.
    assert_eq!(
        r,
        place(&grid, &PlaceOptions::default(), &SolveOptions::default()).unwrap()
    );
}

#[test]
fn place_ranks_a_large_generated_grid() {
    // The old dense path's limit, 2,000 buses (with 40 PFCs): every line end ranked (a few
    // seconds in release; 10,000 buses run in the bench). In a debug build the 2,000 tangent
    // solves dominate (about 50 s on two cores).
    let grid = generate(&GenerateOptions::new(2000, 1).with_pfcs(40)).unwrap();
    let r = place(&grid, &PlaceOptions::default(), &SolveOptions::default()).unwrap();
    let active = grid.lines().iter().filter(|l| l.in_service).count();
    assert_eq!(r.candidates.len(), 2 * active);
    let with: Vec<f64> = r.candidates.iter().filter_map(|c| c.n_h).map(f64::abs).collect();
    assert!(
        with.len() > r.candidates.len() * 9 / 10,
        "{} estimates",
        with.len()
    );
    assert!(with.windows(2).all(|w| w[0] <= w[1]));
    assert!(r.candidates.iter().all(|c| c.n_h.is_some() != c.note.is_some()));
    assert!(r.candidates.iter().all(|c| c.n_h.is_none()
        || [
            c.dp_dn_mw,
            c.converter_mw,
            c.d_losses_mw,
            c.d_worst_loading_percent
        ]
        .iter()
        .all(|x| x.is_some_and(f64::is_finite))));
    // Notes are the candidate grids' validation messages (a sample: each costs a validation).
    for c in r.candidates.iter().filter(|c| c.note.is_some()).step_by(100) {
        let err = candidate_grid(&grid, &c.line, &c.end, c.p_line_mw).unwrap_err();
        assert_eq!(Some(err.to_string()), c.note);
    }
}
