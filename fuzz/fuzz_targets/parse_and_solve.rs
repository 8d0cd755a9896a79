//! Fuzz target: any bytes as a case file. Parsing and solving must never panic; a successful solve
//! must report only finite numbers and a balanced power flow (Σ bus injections = Σ line losses,
//! relative to the size of the powers).
#![no_main]

use hvdcflow::{parse_case, PowerFlow, SolveOptions};
use libfuzzer_sys::fuzz_target;

fn numbers(pf: &PowerFlow) -> Vec<f64> {
    let mut v = vec![
        pf.max_mismatch_pu,
        pf.losses_pu,
        pf.losses_mw,
        pf.shunt_losses_pu,
        pf.shunt_losses_mw,
    ];
    v.extend(&pf.mismatch_history_pu);
    for b in &pf.buses {
        v.extend([b.v_pu, b.v_kv, b.p_pu, b.p_mw]);
    }
    for l in &pf.lines {
        v.extend([
            l.p_from_pu,
            l.p_to_pu,
            l.p_from_mw,
            l.p_to_mw,
            l.loss_pu,
            l.loss_mw,
            l.i_ka,
        ]);
        v.extend(l.loading_percent);
    }
    for p in &pf.pfcs {
        v.extend([p.n_h, p.dv_kv, p.p_pu, p.p_mw, p.converter_mw]);
        v.extend(p.p_target_pu);
        v.extend(p.p_line_pu);
    }
    v
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let grid = match parse_case(text, "fuzz.toml") {
        Ok(g) => g,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    let pf = match grid.solve(&SolveOptions::default()) {
        Ok(pf) => pf,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    for x in numbers(&pf) {
        assert!(x.is_finite(), "solved with a non-finite number {x}");
    }
    let scale = 1.0 + pf.buses.iter().map(|b| b.p_pu.abs()).sum::<f64>();
    let total = pf.total_injection_pu();
    assert!(
        (total - pf.losses_pu).abs() <= 1e-6 * scale,
        "solved, but sum of injections {total} != losses {}",
        pf.losses_pu
    );
});
