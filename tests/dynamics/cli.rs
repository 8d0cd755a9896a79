//! `hvdcflow simulate` and `hvdcflow smallsignal` through the real binary: outputs, plots, JSON
//! fields and exit statuses.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hvdcflow"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp(name: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("hvdcflow-dyn-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

#[test]
fn simulate_writes_the_csv_and_the_plots() {
    let dir = temp("plots");
    let scenario = temp("short.toml");
    // The paper's step, moved earlier and cut short (a debug build runs this test).
    let text = include_str!("../../data/cigre_dcs3_pfc_step.toml")
        .replace("t_end_s = 10.0", "t_end_s = 0.3")
        .replace("t_s = 5.0", "t_s = 0.1")
        .replace("output_step_s = 0.001", "output_step_s = 0.01");
    std::fs::write(&scenario, text).unwrap();
    let (code, out, err) = run(&[
        "simulate",
        "data/cigre_dcs3.toml",
        scenario.to_str().unwrap(),
        "--plot-dir",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let header = out.lines().next().unwrap();
    assert!(header.starts_with("t_s,Bb-A1.v_pu,Bb-A1.p_mw,"), "{header}");
    assert!(
        header.contains(",B1-B4s.p_to_mw,") && header.contains(",SPDC-1.n_h,"),
        "{header}"
    );
    assert_eq!(out.lines().count(), 1 + 31, "header and 31 samples");
    for f in [
        "pfc_line_power.svg",
        "converter_power.svg",
        "dc_voltage.svg",
        "pfc_ratio.svg",
    ] {
        let svg = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("time (s)"), "{f}");
    }
    // JSON.
    let (code, out, _) = run(&[
        "simulate",
        "data/cigre_dcs3.toml",
        scenario.to_str().unwrap(),
        "--format",
        "json",
        "-q",
    ]);
    assert_eq!(code, 0);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(doc["exit_status"], 0);
    assert_eq!(doc["t_s"].as_array().unwrap().len(), 31);
    // Set-points named as the scenario names them.
    assert_eq!(
        doc["events"][0]["event"],
        "secondary layer: power flow at SPDC-1.p_target_pu = 0.4"
    );
    assert_eq!(
        doc["events"][1]["event"],
        "secondary layer: references dispatched"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&scenario);
}

#[test]
fn simulate_errors_and_exit_statuses() {
    let bad = temp("bad.toml");
    std::fs::write(
        &bad,
        "[simulation]\nt_end_s = 1.0\n[[event]]\nt_s = 0.5\nkind = \"step\"\nset = { \"Bb-Q.p_mw\" = 1.0 }\n",
    )
    .unwrap();
    let (code, out, err) = run(&["simulate", "data/cigre_dcs3.toml", bad.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(
        out.is_empty() && err.starts_with("error: ") && err.contains("Bb-Q"),
        "{err}"
    );
    let (code, _, err) = run(&["simulate", "data/cigre_dcs3.toml", "no-such-scenario.toml"]);
    assert_eq!(code, 1);
    assert!(err.contains("no-such-scenario.toml"), "{err}");
    let (code, _, _) = run(&["simulate", "data/cigre_dcs3.toml"]);
    assert_eq!(code, 2, "a missing argument is bad usage");
    let _ = std::fs::remove_file(&bad);
}

#[test]
fn smallsignal_prints_margins_and_modes() {
    let (code, out, err) = run(&["smallsignal", "data/cigre_dcs3.toml"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("SPDC-1") && out.contains("input-node mode") && out.contains("Bb-B4.v_pu"),
        "{out}"
    );
    let (code, out, _) = run(&[
        "smallsignal",
        "data/cigre_dcs3.toml",
        "--format",
        "json",
        "--settling",
        "0.2",
    ]);
    assert_eq!(code, 0);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    let l = &doc["loops"][0];
    assert!(l["gain_margin_db"].as_f64().unwrap() > 6.0);
    assert!(l["phase_margin_deg"].as_f64().unwrap() > 30.0);
    assert!(l["tuning"]["kp"].as_f64().unwrap() > 0.0);
    assert_eq!(l["filter_sweep"]["points"].as_array().unwrap().len(), 8);
    assert!(doc["modes"].as_array().unwrap().len() > 10);
    let (code, _, err) = run(&["smallsignal", "data/cigre_dcs3.toml", "--settling", "-1"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, _) = run(&["smallsignal", "no-such-case.toml"]);
    assert_eq!(code, 1);
}
