//! `hvdcflow timeseries` and `hvdcflow::timeseries`: the profile contract (columns, errors before
//! solving), failed steps, parallel = sequential, warm = cold, `--steps` parts, outages, and the
//! shipped DCS3 year through the binary.

use std::path::Path;
use std::process::Output;

use hvdcflow::timeseries::{self, run, Profile, StepResult, TimeSeriesOptions};
use hvdcflow::{BusKind, Grid, PfcMode, SolveOptions};

use crate::common::cli::{bin, stderr, stdout};
use crate::common::temp::Temp;
use crate::common::{dcs3, dcs3_text};

const YEAR: &str = include_str!("../../data/cigre_dcs3_year.csv");
const CASE: &str = "data/cigre_dcs3.toml";

fn ts(args: &[&str]) -> Output {
    bin().arg("timeseries").args(args).output().expect("run hvdcflow")
}

/// The first `n` data rows of the shipped year, with its header.
fn year_slice(n: usize) -> String {
    YEAR.lines().take(n + 1).map(|l| format!("{l}\n")).collect()
}

/// Parses CSV output into rows of cells (quoted fields, as the `error` column has).
fn cells(text: &str) -> Vec<Vec<String>> {
    crate::common::cli::csv_cells(text)
}

fn expected_columns(grid: &Grid) -> Vec<String> {
    let mut h: Vec<String> = ["step", "converged", "iterations", "max_mismatch_pu", "losses_mw"]
        .map(String::from)
        .to_vec();
    for b in grid.buses() {
        h.push(format!("{}.v_pu", b.id));
        h.push(format!("{}.p_mw", b.id));
    }
    for l in grid.lines() {
        h.push(format!("{}.p_from_mw", l.id));
        h.push(format!("{}.p_to_mw", l.id));
        h.push(format!("{}.loading_percent", l.id));
    }
    for p in grid.pfcs() {
        for f in ["n_h", "p_mw", "converter_mw", "target_met"] {
            h.push(format!("{}.{f}", p.id));
        }
    }
    h.push("violations".into());
    h.push("error".into());
    h
}

#[test]
fn columns_are_the_contracts_in_order() {
    let grid = dcs3();
    let p = Temp::with("cols.csv", year_slice(3));
    let o = ts(&[CASE, p.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = cells(&stdout(&o));
    let expected = expected_columns(&grid);
    assert_eq!(rows[0], expected);
    assert_eq!(timeseries::columns(&grid), expected);
    assert_eq!(rows.len(), 4);
    for (k, r) in rows[1..].iter().enumerate() {
        assert_eq!(r.len(), expected.len());
        // The label is copied unchanged.
        assert_eq!(r[0], YEAR.lines().nth(k + 1).unwrap().split(',').next().unwrap());
        assert_eq!(r[1], "true");
        // violations, then an empty error.
        assert_eq!(r[r.len() - 2], "0");
        assert_eq!(r.last().unwrap(), "");
    }
    // --quiet: nothing on standard error.
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
}

#[test]
fn a_failed_step_has_empty_cells_and_the_run_goes_on() {
    let text = "step,Bb-B1.p_mw\nok0,-250\nabsurd,-1e5\nok2,-300\n";
    let p = Temp::with("fail.csv", text);
    let o = ts(&[CASE, p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let rows = cells(&stdout(&o));
    let n = expected_columns(&dcs3()).len();
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r.len() == n));
    assert_eq!(rows[1][1], "true");
    assert_eq!(rows[3][1], "true");
    let bad = &rows[2];
    assert_eq!(bad[0], "absurd");
    assert_eq!(bad[1], "false");
    // Newton ran: iterations and the mismatch of its last iterate are filled in.
    assert!(bad[2].parse::<usize>().unwrap() > 0, "{bad:?}");
    assert!(
        bad[3].is_empty() || bad[3].parse::<f64>().unwrap() > 0.0,
        "{bad:?}"
    );
    assert!(bad[4..n - 1].iter().all(String::is_empty), "{bad:?}");
    // The reason is the last column, the one on standard error, and empty on success.
    let reason = &bad[n - 1];
    assert!(!reason.is_empty());
    assert!(rows[1][n - 1].is_empty() && rows[3][n - 1].is_empty());
    let err = stderr(&o);
    assert!(err.contains("1 of 3 steps failed"), "{err}");
    assert!(err.contains(&format!("absurd (line 3: {reason})")), "{err}");
    // The raw line quotes the reason (it holds commas and quotes).
    let raw = stdout(&o).lines().nth(2).unwrap().to_string();
    assert!(
        raw.ends_with(&format!("\"{}\"", reason.replace('"', "\"\""))),
        "{raw}"
    );
    // The step after the failure is the cold solve of its own set-points.
    let grid = dcs3();
    let pf = with_bus_p(&grid, "Bb-B1", -300.0)
        .solve(&SolveOptions::default())
        .unwrap();
    let v: f64 = rows[3][7].parse().unwrap();
    assert!((v - pf.bus("Bb-B1").unwrap().v_pu).abs() < 1e-10);
}

fn with_bus_p(grid: &Grid, id: &str, p_mw: f64) -> Grid {
    let hvdcflow::GridParts {
        name,
        bases,
        mut buses,
        lines,
        pfcs,
        dcdcs,
        ..
    } = grid.clone().into_parts();
    for b in &mut buses {
        if b.id == id {
            b.kind = BusKind::P { p_mw };
        }
    }
    Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap()
}

#[test]
fn bad_profiles_are_exit_1_naming_line_column_and_value() {
    let cases: &[(&str, &[&str])] = &[
        (
            "step,Bb-X.p_mw\n0,1\n",
            &["line 1", "column \"Bb-X.p_mw\"", "Bb-X"],
        ),
        (
            "step,Bb-B1.q_mw\n0,1\n",
            &["line 1", "column \"Bb-B1.q_mw\"", "q_mw"],
        ),
        ("step,Bb-A1.p_mw\n0,1\n", &["line 1", "Bb-A1.p_mw", "slack"]),
        ("step,SPDC-1.n_h\n0,0.01\n", &["line 1", "SPDC-1.n_h", "fixed"]),
        (
            "step,SPDC-1.i_target_ka\n0,0.1\n",
            &["line 1", "current mode", "is power"],
        ),
        (
            "step,Bb-B1.p_mw\n0,-250\n1,-250\n2,abc\n",
            &["line 4", "column \"Bb-B1.p_mw\"", "value \"abc\""],
        ),
        (
            "step,Bb-B1.p_mw,Bb-B1.p_pu\n0,-250,-0.5\n",
            &["line 1", "Bb-B1.p_pu", "same quantity"],
        ),
        (
            "step,A1-B1.in_service\n0,1\n1,2\n",
            &["line 3", "A1-B1.in_service", "value \"2\"", "0 or 1"],
        ),
        (
            "step,Bb-A1.v_pu\n0,1\n1,50\n",
            &["line 3", "Bb-A1.v_pu", "value \"50\""],
        ),
        ("step,Bb-B1.p_mw\n0,-250\n1,-250,7\n", &["line 3", "3 cells"]),
        ("time,Bb-B1.p_mw\n0,-250\n", &["line 1", "`step`"]),
        ("step,Bb-B1.p_mw\n0,NaN\n", &["line 2", "value \"NaN\""]),
    ];
    let grid = dcs3();
    for (k, (text, needles)) in cases.iter().enumerate() {
        let p = Temp::with(&format!("bad{k}.csv"), text);
        let o = ts(&[CASE, p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{text}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{text}: nothing is solved or printed");
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{err}");
        for n in *needles {
            assert!(err.contains(n), "{text}: `{n}` not in {err}");
        }
        // The library gives the same error, with its parts.
        let e = Profile::parse(text, "p.csv", &grid).unwrap_err();
        assert!(e.line.is_some(), "{e}");
    }
    let e = Profile::parse("step,Bb-B1.p_mw\n0,-250\n1,x\n", "p.csv", &grid).unwrap_err();
    assert_eq!(
        (e.line, e.column.as_deref(), e.value.as_deref()),
        (Some(3), Some("Bb-B1.p_mw"), Some("x"))
    );
}

fn assert_same(a: &[StepResult], b: &[StepResult], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!((x.row, x.converged), (y.row, y.converged));
        let (Some(s), Some(t)) = (&x.state, &y.state) else {
            assert!(x.state.is_none() && y.state.is_none());
            continue;
        };
        let pairs = [
            (&s.bus_v_pu, &t.bus_v_pu, 1.0),
            (&s.pfc_n_h, &t.pfc_n_h, 1.0),
            // Powers, MW: within ten times the state tolerance in pu (500 MW base); they are
            // sums of terms the mismatch tolerance bounds.
            (&s.bus_p_mw, &t.bus_p_mw, 5000.0),
            (&s.line_p_from_mw, &t.line_p_from_mw, 5000.0),
            (&s.line_p_to_mw, &t.line_p_to_mw, 5000.0),
            (&s.pfc_p_mw, &t.pfc_p_mw, 5000.0),
        ];
        for (u, w, scale) in pairs {
            for (p, q) in u.iter().zip(w.iter()) {
                assert!((p - q).abs() <= tol * scale, "row {}: {p} vs {q}", x.row);
            }
        }
        assert!((s.losses_mw - t.losses_mw).abs() <= tol * 5000.0);
        assert_eq!(s.pfc_target_met, t.pfc_target_met);
    }
}

#[test]
fn parallel_equals_sequential_bitwise() {
    let grid = dcs3();
    let profile = Profile::parse(&year_slice(200), "year", &grid).unwrap();
    for chunk_len in [16, 64, 256] {
        let par = TimeSeriesOptions {
            chunk_len,
            ..TimeSeriesOptions::default()
        };
        let seq = TimeSeriesOptions {
            parallel: false,
            ..par.clone()
        };
        let a = run(&grid, &profile, &par).unwrap();
        let b = run(&grid, &profile, &seq).unwrap();
        assert_eq!(a.len(), 200);
        assert!(a.iter().all(|s| s.converged));
        assert_eq!(a, b, "chunk {chunk_len}: not bitwise equal");
    }
}

#[test]
fn warm_start_gives_the_cold_state_and_the_full_report() {
    let grid = dcs3();
    let profile = Profile::parse(&year_slice(200), "year", &grid).unwrap();
    let warm = run(&grid, &profile, &TimeSeriesOptions::default()).unwrap();
    let cold = run(
        &grid,
        &profile,
        &TimeSeriesOptions {
            warm_start: false,
            ..TimeSeriesOptions::default()
        },
    )
    .unwrap();
    assert_same(&warm, &cold, 1e-10);
    // Warm starts save iterations.
    let it = |r: &[StepResult]| r.iter().map(|s| s.iterations).sum::<usize>();
    assert!(it(&warm) < it(&cold), "{} vs {}", it(&warm), it(&cold));
    // Every 25th step against the library's full report of the case with the step's set-points.
    for r in (0..200).step_by(25) {
        // The row as written: four bus powers in MW, then SPDC-1's target in pu.
        let row = profile.row(r).unwrap();
        let mut g = with_bus_p(&grid, "Bb-C2", row[0]);
        g = with_bus_p(&g, "Bb-D1", row[1]);
        g = with_bus_p(&g, "Bb-B1", row[2]);
        g = with_bus_p(&g, "Bb-B2", row[3]);
        let hvdcflow::GridParts {
            name,
            bases,
            buses,
            lines,
            mut pfcs,
            dcdcs,
            ..
        } = g.into_parts();
        pfcs[0].mode = PfcMode::Power {
            p_target_mw: row[4] * 500.0,
        };
        let g = Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap();
        let pf = g.solve(&SolveOptions::default()).unwrap();
        let s = warm[r].state.as_ref().unwrap();
        for (k, b) in pf.buses.iter().enumerate() {
            assert!((s.bus_v_pu[k] - b.v_pu).abs() < 1e-10, "step {r} bus {}", b.id);
            assert!((s.bus_p_mw[k] - b.p_mw).abs() < 1e-7, "step {r} bus {}", b.id);
        }
        for (k, l) in pf.lines.iter().enumerate() {
            assert!(
                (s.line_p_from_mw[k] - l.p_from_mw).abs() < 1e-7,
                "step {r} line {}",
                l.id
            );
            assert!((s.line_p_to_mw[k] - l.p_to_mw).abs() < 1e-7);
            let (a, b) = (s.line_loading_percent[k].unwrap(), l.loading_percent.unwrap());
            assert!((a - b).abs() < 1e-7);
        }
        let p = &pf.pfcs[0];
        assert!((s.pfc_n_h[0] - p.n_h).abs() < 1e-10);
        assert!((s.pfc_p_mw[0] - p.p_mw).abs() < 1e-7);
        assert!((s.pfc_converter_mw[0] - p.converter_mw).abs() < 1e-7);
        assert!((s.losses_mw - pf.losses_mw).abs() < 1e-7);
        assert_eq!(s.pfc_target_met[0], p.target_met);
        assert_eq!(s.violations, pf.violations.len());
        // The target is met: the line delivers it into Bb-B4s.
        assert!((-pf.line("B1-B4s").unwrap().p_to_mw - row[4] * 500.0).abs() < 1e-6);
    }
}

#[test]
fn steps_parts_concatenate_to_the_whole() {
    let p = Temp::with("parts.csv", year_slice(600));
    let p = p.to_str().unwrap();
    let whole = ts(&[CASE, p, "--quiet"]);
    assert_eq!(whole.status.code(), Some(0));
    let whole = stdout(&whole);
    // Split at the chunk boundary (256): bitwise the same text, by cat with --no-header.
    let a = ts(&[CASE, p, "--quiet", "--steps", "0..256"]);
    let b = ts(&[CASE, p, "--quiet", "--steps", "256..512", "--no-header"]);
    let c = ts(&[CASE, p, "--quiet", "--steps", "512..100000", "--no-header"]);
    for o in [&a, &b, &c] {
        assert_eq!(o.status.code(), Some(0), "{}", stderr(o));
    }
    assert_eq!(format!("{}{}{}", stdout(&a), stdout(&b), stdout(&c)), whole);
    // Split anywhere, every part with its header, joined by `tail -n +2`: the same rows, equal to
    // the solver tolerance (the second part starts cold where the whole run was warm).
    let d = stdout(&ts(&[CASE, p, "--quiet", "--steps", "0..100"]));
    let e = stdout(&ts(&[CASE, p, "--quiet", "--steps", "100..600"]));
    let mut joined = d.clone();
    joined.extend(e.lines().skip(1).map(|l| format!("{l}\n")));
    let (w, j) = (cells(&whole), cells(&joined));
    assert_eq!(w.len(), 601);
    assert_eq!(w.len(), j.len());
    for (x, y) in w.iter().zip(&j) {
        assert_eq!(x.len(), y.len());
        assert_eq!(x[0..2], y[0..2]);
        for (p, q) in x[4..].iter().zip(&y[4..]) {
            match (p.parse::<f64>(), q.parse::<f64>()) {
                (Ok(p), Ok(q)) => assert!((p - q).abs() < 1e-7, "{p} vs {q}"),
                _ => assert_eq!(p, q),
            }
        }
    }
    // A bad range is a usage error.
    let o = ts(&[CASE, p, "--steps", "5..2"]);
    assert_eq!(o.status.code(), Some(2));
    let o = ts(&[CASE, p, "--steps", "x"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn outages_rebuild_the_problem_and_an_invalid_one_fails_its_step() {
    let grid = dcs3();
    let text = "step,A1-B1.in_service,Bb-A1.in_service,Bb-A1.v_pu\n\
                0,1,1,1.0\n1,0,1,1.0\n2,1,1,1.01\n3,1,0,1.0\n4,0,1,0.99\n";
    let profile = Profile::parse(text, "out.csv", &grid).unwrap();
    let r = run(&grid, &profile, &TimeSeriesOptions::default()).unwrap();
    assert_eq!(
        r.iter().map(|s| s.converged).collect::<Vec<_>>(),
        [true, true, true, false, true]
    );
    // A1-B1 out: no flow, and the state is that of the case with the line out.
    let s1 = r[1].state.as_ref().unwrap();
    let k = grid.line_index("A1-B1").unwrap().index();
    assert_eq!((s1.line_p_from_mw[k], s1.line_p_to_mw[k]), (0.0, 0.0));
    let hvdcflow::GridParts {
        name,
        bases,
        buses,
        mut lines,
        pfcs,
        dcdcs,
        ..
    } = grid.clone().into_parts();
    lines[k].in_service = false;
    let out = Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap();
    let pf = out.solve(&SolveOptions::default()).unwrap();
    for (i, b) in pf.buses.iter().enumerate() {
        assert!((s1.bus_v_pu[i] - b.v_pu).abs() < 1e-10);
    }
    // The slack's voltage follows v_pu, also on the rebuilt problem.
    assert_eq!(r[2].state.as_ref().unwrap().bus_v_pu[0], 1.01);
    assert_eq!(r[4].state.as_ref().unwrap().bus_v_pu[0], 0.99);
    // Without the slack the case is invalid: that step fails with the reason, the others run.
    assert!(
        r[3].error.as_ref().unwrap().to_string().contains("invalid"),
        "{:?}",
        r[3].error
    );
    // Nothing was iterated: 0 iterations, no mismatch (the README says so).
    assert_eq!(r[3].iterations, 0);
    assert!(r[3].max_mismatch_pu.is_nan());
    // Through the binary: the same row, its reason in `error`.
    let p = Temp::with("outage.csv", text);
    let o = ts(&[CASE, p.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let rows = cells(&stdout(&o));
    let bad = &rows[4];
    assert_eq!(&bad[..4], ["3", "false", "0", ""], "{bad:?}");
    assert!(bad.last().unwrap().contains("invalid"), "{bad:?}");
    assert!(rows.iter().all(|r| r.len() == rows[0].len()));
}

#[test]
fn output_dir_writes_timeseries_and_summary() {
    let p = Temp::with("dir.csv", "step,Bb-B1.p_mw\n0,-250\n1,-1e5\n");
    let dir = Temp::new("out");
    let o = ts(&[CASE, p.to_str().unwrap(), "--output-dir", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3));
    assert!(
        o.stdout.is_empty(),
        "--output-dir alone leaves standard output empty"
    );
    let t = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(t.lines().count(), 3);
    let s = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let rows = cells(&s);
    assert_eq!(
        rows[0][..5],
        ["case", "profile", "steps", "converged_steps", "failed_steps"]
    );
    assert_eq!(rows[1][2..5], ["2", "1", "1"]);
    assert_eq!(rows[1].last().unwrap(), "1");
    // -o FILE as well.
    let f = Temp::new("o.csv");
    let o = ts(&[CASE, p.to_str().unwrap(), "-o", f.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(3));
    assert_eq!(std::fs::read_to_string(&f).unwrap(), t);
}

#[test]
fn the_shipped_year_runs_through_the_binary() {
    assert_eq!(YEAR.lines().count(), 8761, "8,760 hourly rows and a header");
    let started = std::time::Instant::now();
    let o = ts(&[CASE, "data/cigre_dcs3_year.csv", "--quiet"]);
    let took = started.elapsed();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = cells(&stdout(&o));
    assert_eq!(rows.len(), 8761);
    let h = &rows[0];
    let loading: Vec<usize> = (0..h.len())
        .filter(|&k| h[k].ends_with(".loading_percent"))
        .collect();
    let mut max_loading = 0.0f64;
    for r in &rows[1..] {
        assert_eq!(r[1], "true");
        assert_eq!(r[h.len() - 3], "true", "SPDC-1 meets its target");
        for &k in &loading {
            max_loading = max_loading.max(r[k].parse().unwrap());
        }
    }
    assert!(
        max_loading < 100.0,
        "every line within its rating: {max_loading} %"
    );
    assert!(took.as_secs_f64() < 30.0, "{took:?}");
}

#[test]
fn profile_on_standard_input_and_a_mismatched_grid() {
    let mut child = bin()
        .args(["timeseries", CASE, "-", "--quiet"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        let mut stdin = child.stdin.take().unwrap();
        stdin.write_all(b"step,Bb-C2.p_pu\n\"a,b\",0.5\n").unwrap();
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).lines().nth(1).unwrap().starts_with("\"a,b\",true,"));
    let o = ts(&["-", "-"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "case and profile both on standard input"
    );
    // A missing profile file is exit 1, naming it.
    let o = ts(&[CASE, "no/such/profile.csv"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no/such/profile.csv"));
    // A profile parsed against another grid is refused, not solved.
    let other = hvdcflow::GridBuilder::new("two", 500.0, 800.0, hvdcflow::Configuration::Bipolar)
        .slack("S", 1.0)
        .p_bus("A", -100.0)
        .line_per_km("S-A", "S", "A", 0.0114, 100.0, 1)
        .build()
        .unwrap();
    let profile = Profile::parse("step,A.p_mw\n0,-50\n", "p", &other).unwrap();
    assert!(run(&dcs3(), &profile, &TimeSeriesOptions::default()).is_err());
    assert!(Path::new(env!("CARGO_BIN_EXE_hvdcflow")).exists());
}

fn with_pfc_mode(grid: &Grid, mode: PfcMode) -> Grid {
    let hvdcflow::GridParts {
        name,
        bases,
        buses,
        lines,
        mut pfcs,
        dcdcs,
        ..
    } = grid.clone().into_parts();
    pfcs[0].mode = mode;
    Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap()
}

#[test]
fn a_target_beyond_the_limit_is_held_and_reported_not_met() {
    // SPDC-1 with |n_H| <= 0.003: 0.5 pu needs -0.00197, 1.5 pu needs more.
    let hvdcflow::GridParts {
        name,
        bases,
        buses,
        lines,
        mut pfcs,
        dcdcs,
        ..
    } = dcs3().into_parts();
    pfcs[0].n_h_max = 0.003;
    let grid = Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap();
    let case = Temp::with("lim.toml", hvdcflow::to_toml(&grid));
    let text = "step,SPDC-1.p_target_pu\n0,0.5\n1,1.5\n2,0.45\n";
    let profile = Profile::parse(text, "lim.csv", &grid).unwrap();
    let r = run(&grid, &profile, &TimeSeriesOptions::default()).unwrap();
    assert!(r.iter().all(|s| s.converged), "{:?}", r[1].error);
    let met: Vec<Option<bool>> = r
        .iter()
        .map(|s| s.state.as_ref().unwrap().pfc_target_met[0])
        .collect();
    assert_eq!(met, [Some(true), Some(false), Some(true)]);
    // The held step is the library's solve of that target.
    let g = with_pfc_mode(&grid, PfcMode::Power { p_target_mw: 750.0 });
    let pf = g.solve(&SolveOptions::default()).unwrap();
    let s = r[1].state.as_ref().unwrap();
    assert_eq!(s.pfc_n_h[0], pf.pfcs[0].n_h);
    assert_eq!(s.pfc_n_h[0].abs(), 0.003, "held at the limit");
    assert_eq!(s.violations, pf.violations.len());
    // With strict limits the step fails instead, and the run goes on.
    let strict = TimeSeriesOptions {
        solve: SolveOptions {
            strict_limits: true,
            ..SolveOptions::default()
        },
        ..TimeSeriesOptions::default()
    };
    let r = run(&grid, &profile, &strict).unwrap();
    assert_eq!(
        r.iter().map(|s| s.converged).collect::<Vec<_>>(),
        [true, false, true]
    );
    assert!(r[1].error.as_ref().unwrap().to_string().contains("out of reach"));
    // Through the binary: target_met is false in the CSV, exit 0.
    let p = Temp::with("lim.csv", text);
    let o = ts(&[case.to_str().unwrap(), p.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = cells(&stdout(&o));
    let n = rows[0].len();
    assert_eq!(rows[2][n - 3], "false");
    assert_eq!(rows[1][n - 3], "true");
}

#[test]
fn violations_are_counted_as_the_report_lists_them() {
    let grid = dcs3();
    // A slack at 1.099 pu puts the offshore buses above the default 1.1 pu limit.
    let text = "step,Bb-A1.v_pu\n0,1.0\n1,1.099\n";
    let profile = Profile::parse(text, "v.csv", &grid).unwrap();
    let r = run(&grid, &profile, &TimeSeriesOptions::default()).unwrap();
    let hvdcflow::GridParts {
        name,
        bases,
        mut buses,
        lines,
        pfcs,
        dcdcs,
        ..
    } = grid.clone().into_parts();
    buses[0].kind = BusKind::Slack { v_pu: 1.099 };
    let g = Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap();
    let pf = g.solve(&SolveOptions::default()).unwrap();
    assert!(!pf.violations.is_empty());
    assert_eq!(r[0].state.as_ref().unwrap().violations, 0);
    assert_eq!(r[1].state.as_ref().unwrap().violations, pf.violations.len());
}

#[test]
fn current_mode_targets_follow_i_target_ka() {
    let grid = with_pfc_mode(&dcs3(), PfcMode::Current { i_target_ka: 0.3 });
    let text = "step,SPDC-1.i_target_ka\n0,0.3\n1,0.25\n2,\n";
    let profile = Profile::parse(text, "i.csv", &grid).unwrap();
    let r = run(&grid, &profile, &TimeSeriesOptions::default()).unwrap();
    for (k, i_ka) in [(0, 0.3), (1, 0.25), (2, 0.3)] {
        let pf = with_pfc_mode(&grid, PfcMode::Current { i_target_ka: i_ka })
            .solve(&SolveOptions::default())
            .unwrap();
        let s = r[k].state.as_ref().unwrap();
        assert!((s.pfc_n_h[0] - pf.pfcs[0].n_h).abs() < 1e-10, "step {k}");
        assert!((pf.pfcs[0].i_line_ka.unwrap() - i_ka).abs() < 1e-8);
        assert_eq!(s.pfc_target_met[0], Some(true));
    }
}

#[test]
fn strict_limits_and_fail_on_violation_on_the_command_line() {
    // SPDC-1 may insert only ±0.001 while 0.5 pu needs −0.00197: held by default, a failed step
    // with --strict-limits. Bb-D1's band ends at 1.005 pu while it sits near 1.008: a violation.
    let case = dcs3_text()
        .replacen(
            "n_h = 0.0                        # initial guess",
            "n_h = 0.0\nn_h_max = 0.001",
            1,
        )
        .replacen("id = \"Bb-D1\"", "id = \"Bb-D1\"\nv_max_pu = 1.005", 1);
    let case = Temp::with("limits-case.toml", &case);
    let profile = Temp::with("limits-profile.csv", "step,SPDC-1.p_target_pu\n0,0.5\n1,0.45\n");
    let (case, profile) = (case.to_str().unwrap(), profile.to_str().unwrap());
    let held = ts(&[case, profile, "--quiet"]);
    assert_eq!(held.status.code(), Some(0), "{}", stderr(&held));
    let rows = cells(&stdout(&held));
    let met = rows[0]
        .iter()
        .position(|c| c == "SPDC-1.target_met")
        .expect("target_met column");
    assert_eq!(rows[1][met], "false");
    let strict = ts(&[case, profile, "--quiet", "--strict-limits"]);
    assert_eq!(strict.status.code(), Some(3), "{}", stderr(&strict));
    assert!(stderr(&strict).contains("out of reach"), "{}", stderr(&strict));
    let violating = ts(&[case, profile, "--quiet", "--fail-on-violation"]);
    assert_eq!(violating.status.code(), Some(4), "{}", stderr(&violating));
    assert!(stderr(&violating).contains("violation"));
    // ... and the subcommand's help documents that exit status.
    let help = ts(&["--help"]);
    assert!(
        stdout(&help).contains("4 every step converged, but with --fail-on-violation"),
        "{}",
        stdout(&help)
    );
    // The shipped year has none: the flag changes nothing there.
    let clean = Temp::with("clean.csv", year_slice(24));
    let out = ts(&[CASE, clean.to_str().unwrap(), "--quiet", "--fail-on-violation"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

#[test]
fn a_dcdc_power_set_point_column_follows_the_case() {
    // Issue 11's set-point type covers DC/DC targets: `<dcdc>.p_mw` / `.p_pu` in a profile.
    let grid = hvdcflow::load_case(crate::common::path("data/cigre_b4.toml")).unwrap();
    let text = "step,Cd-E1.p_mw,Cd-B1.p_pu\n0,,\n1,250,1.0\n";
    let profile = Profile::parse(text, "dcdc.csv", &grid).unwrap();
    let r = run(&grid, &profile, &TimeSeriesOptions::default()).unwrap();
    assert!(
        r.iter().all(|s| s.converged),
        "{:?}",
        r.iter().map(|s| &s.error).collect::<Vec<_>>()
    );
    let s_base = grid.bases().power_mw;
    let direct = grid
        .edit(|g| {
            for (id, mw) in [("Cd-E1", 250.0), ("Cd-B1", s_base)] {
                let d = g.dcdcs.iter_mut().find(|d| d.id == id).unwrap();
                d.mode = hvdcflow::DcdcMode::Power { p_mw: mw };
            }
        })
        .unwrap()
        .solve(&SolveOptions::default())
        .unwrap();
    let s = r[1].state.as_ref().unwrap();
    for (k, b) in direct.buses.iter().enumerate() {
        assert!((s.bus_v_pu[k] - b.v_pu).abs() < 1e-10, "bus {}", b.id);
    }
    // Step 0 keeps the case's set-points.
    let base = grid.solve(&SolveOptions::default()).unwrap();
    let s0 = r[0].state.as_ref().unwrap();
    for (k, b) in base.buses.iter().enumerate() {
        assert!((s0.bus_v_pu[k] - b.v_pu).abs() < 1e-10, "bus {}", b.id);
    }
    // A fixed DC/DC has no power set-point.
    let fixed = grid
        .edit(|g| g.dcdcs[0].mode = hvdcflow::DcdcMode::Fixed)
        .unwrap();
    let id = &fixed.dcdcs()[0].id;
    let e = Profile::parse(&format!("step,{id}.p_mw\n0,1\n"), "x.csv", &fixed).unwrap_err();
    assert!(e.to_string().contains("applies to a dcdc in power mode"), "{e}");
}
