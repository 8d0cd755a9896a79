//! Where the time and the memory of `hvdcflow solve CASE --format json` go, phase by phase: read
//! the file, parse the TOML into the records (`io::toml::read::parse_records`), records → validated grid,
//! network and problem, solve, report, JSON rendered and written (streamed to `/dev/null`). Each line gives the phase's wall time,
//! the resident set after it and the peak so far (Linux `/proc/self/status`).
//!
//! ```text
//! cargo run --release --example cli_phases -- big.toml
//! ```

use std::io::Write;
use std::time::Instant;

use hvdcflow::io::toml::read::parse_records;
use hvdcflow::render::json::write_json_document_with;
use hvdcflow::solution::Prepared;
use hvdcflow::SolveOptions;

/// `VmRSS` and `VmHWM` in MB (0 where `/proc` is not there).
fn rss_mb() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = |key: &str| {
        status
            .lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (kb("VmRSS:") / 1024.0, kb("VmHWM:") / 1024.0)
}

/// CPU time of this thread so far, ms (`/proc/thread-self/schedstat`: time on the CPU in ns),
/// which the other processes of a loaded machine do not inflate as they do the wall time.
fn cpu_ms() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(0.0, |ns| ns / 1e6)
}

fn main() {
    let path = std::env::args().nth(1).expect("usage: cli_phases CASE.toml");
    let start = Instant::now();
    let cpu_start = cpu_ms();
    let (mut last, mut last_cpu) = (start, cpu_start);
    let mut phase = |name: &str| {
        let (now, cpu) = (Instant::now(), cpu_ms());
        let (rss, hwm) = rss_mb();
        println!(
            "{name:<22} wall {:>7.1} ms   cpu {:>7.1} ms   rss {rss:>7.1} MB   peak {hwm:>7.1} MB",
            (now - last).as_secs_f64() * 1e3,
            cpu - last_cpu
        );
        (last, last_cpu) = (now, cpu);
    };
    let text = std::fs::read_to_string(&path).expect("readable UTF-8 file");
    phase("read file");
    let records = parse_records(&text, &path).expect("a valid case");
    phase("TOML -> records");
    drop(text);
    let grid = records.into_grid().expect("a valid case");
    phase("records -> grid");
    let options = SolveOptions::default();
    let mut prepared = Prepared::new(&grid, &options);
    prepared.warm_start = false;
    phase("network + problem");
    let solution = prepared.solve().expect("a solvable case");
    phase("solve");
    let pf = solution.report();
    phase("report");
    let out = std::fs::File::create("/dev/null").expect("/dev/null");
    let mut out = std::io::BufWriter::with_capacity(1 << 16, out);
    write_json_document_with(&mut out, &pf, &grid.bases(), 0, None).expect("written");
    out.flush().expect("written");
    phase("JSON render + write");
    let (_, hwm) = rss_mb();
    println!(
        "{:<22} wall {:>7.1} ms   cpu {:>7.1} ms   peak {hwm:.1} MB",
        "total",
        start.elapsed().as_secs_f64() * 1e3,
        cpu_ms() - cpu_start
    );
}
