//! The long help texts of the command line: the case format, the sign conventions, the output
//! conventions and the exit statuses. Kept apart from `args.rs` so that the argument parsing stays
//! readable; `tests/cli/cli_scripts.rs` checks that `--help` shows them.

/// The long help of the top level: every example and convention.
pub fn top() -> String {
    format!("{SOLVE_EXAMPLES}\n{OTHER_EXAMPLES}\n\n{CASE_FORMAT}\n\n{SIGNS}\n\n{OUTPUT_AND_EXIT}")
}

/// The long help of `solve`.
pub fn solve() -> String {
    format!("{SOLVE_EXAMPLES}\n\n{CASE_FORMAT}\n\n{SIGNS}\n\n{OUTPUT_AND_EXIT}")
}

/// The long help of `validate`.
pub fn validate() -> String {
    format!("{CASE_FORMAT}\n\n{OUTPUT_AND_EXIT}")
}

/// Examples of `solve`. Every line that starts with `hvdcflow ` is run by `tests/cli/cli.rs`, from
/// the crate root, so they must work there and must not write files.
pub const SOLVE_EXAMPLES: &str = "\
Examples:
  hvdcflow solve data/cigre_dcs3.toml                        # Table III: SPDC-1 holds 0.5 pu
  hvdcflow solve data/cigre_dcs3.toml --pfc SPDC-1=blocked   # Table II: base case, n_H = 0
  hvdcflow solve data/cigre_dcs3.toml --pfc SPDC-1=p_pu:0.4 --format json
  hvdcflow solve data/cigre_dcs3.toml --format csv --table lines";

/// The case format, in brief.
pub const CASE_FORMAT: &str = "\
Case file (TOML; unknown keys are errors; give each power as _mw or _pu, not both;
docs/case-format.md has every key, unit and default):
  [grid]    name, base_power_mw (MW, whole grid), base_voltage_kv (kV, across the current loop:
            pole to pole for bipolar/symmetric monopole), configuration = bipolar |
            symmetric_monopole | asymmetric_monopole, v_min_pu (0.9), v_max_pu (1.1)
  [[bus]]   id, type = slack (v_pu) | p (p_mw or p_pu, default 0) |
            droop (v_set_pu, p_set_mw or p_set_pu, droop_pu = k, deadband_pu (0): the
            droop law below), base_voltage_kv (the grid's), v_min_pu, v_max_pu, in_service
  [[line]]  id, from, to, one of r_ohm_per_km (Ohm/km per conductor and circuit, with length_km)
            | r_ohm (per conductor and circuit) | r_pu (loop, whole line, circuits = 1),
            circuits (1), rated_current_ka (per circuit), g_us_per_km (uS/km per conductor),
            kind = cable | overhead, rating_mw, in_service
  [[pfc]]   id, input (shunt terminal), output (series terminal), mode = blocked | fixed (n_h)
            | power (line, at = output, p_target_pu or p_target_mw) | current (line, at,
            i_target_ka), n_h (initial guess), n_h_max (0.25), n_h_min (-n_h_max), rating_mw,
            in_service
  [[dcdc]]  id, input, output, mode = fixed (ratio: V_out/V_in in kV) | power (p_mw or p_pu,
            input -> output), ratio_min, ratio_max, rating_mw, in_service";

/// The sign conventions.
pub const SIGNS: &str = "\
Sign conventions:
  bus p        net injection into the DC grid, + = generation
  line p_from  power from the from bus into the line; p_to: from the to bus into the line;
               loss = p_from + p_to, received at to = -p_to; i_ka per circuit, from -> to
  pfc          V_out = (1 + n_H) * V_in; p: power through the device, output -> input;
               converter_mw = |dV * I|; a power target is the power out of the line into `at`
  dcdc         V_out = ratio * V_in in kV; p_mw: power through the device, input -> output
  droop bus    P = P_set - (V - V_ref)/k, all in pu; V_ref = V (so P = P_set) while
               |V - V_set| <= deadband_pu, else the nearer band edge V_set +- deadband_pu
  island       buses joined by lines and PFCs in service; a DC/DC converter links two islands";

/// Output conventions and exit statuses.
pub const OUTPUT_AND_EXIT: &str = "\
Output (solve; validate takes --format, -o and --quiet only):
  --format table  aligned text tables (default)
  --format json   exactly one JSON document on every exit status, with \"exit_status\";
                  exit 1 and 2: {\"error\", \"exit_status\"} (on standard output when -o
                  or --output-dir is what cannot be written); exit 3 adds iterations,
                  mismatch_history_pu, worst_equation and last_iterate; exit 4: the result
                  with \"error\"
  --format csv    one plain CSV table (one header row): the buses, or the table chosen with
                  --table buses|lines|pfcs|dcdcs|islands|violations|summary; --table all gives the older
                  sectioned CSV (blank-line separated tables, not one table)
  -o FILE         write that output to FILE instead of standard output (-: standard output)
  --output-dir D  write buses, lines, pfcs, dcdcs, islands, violations and summary .csv to D
                  (standard output then stays empty unless --format or -o is given too)
  --quiet         no information lines on standard error; errors are still printed there
  CASE = -        read the case from standard input (at most 256 MiB)

Exit status:
  0  solved (validate: the case is valid; generate: the case was written)
  1  the case could not be read or is invalid (file, element, field and value are named)
  2  bad command-line usage (also a bad --pfc, generate's bad sizes), or an output that cannot be
     written (-o FILE, --output-dir, --plot, standard output)
  3  the case is valid but the solve failed (no convergence, singular Jacobian, a line too short
     to resolve, a non-finite result; with --strict-limits a target beyond a converter's limits)
  4  solved, but with --fail-on-violation a voltage, current or rating is beyond its limit";

/// Examples of the other subcommands, shown by the top-level `--help` only.
// (`\x20`: a line continuation drops the next line's leading blanks, and this first line needs two.)
pub const OTHER_EXAMPLES: &str = "\
\x20 hvdcflow validate data/cigre_dcs3.toml                       # 8 buses, 8 lines, 1 PFC, 0 DC/DC converters: valid
  hvdcflow generate 300 --seed 1 --pfcs 3 -o big.toml          # a realistic 300-bus grid
  hvdcflow solve big.toml --solver sparse --output-dir results/
  cat data/cigre_dcs3.toml | hvdcflow solve - --format json";

/// The long help of `contingency`.
pub const CONTINGENCY: &str = "\
Each outage is solved twice: every PFC blocked, and the PFCs in their modes. Outcomes: converged,
islanded without slack (an island with no slack or droop bus: the message names its buses),
no voltage reference (a section joined to the rest only through power-mode converters, without a
slack or droop bus, and no fallback applies), invalid (another validation error), beyond
loadability (no power flow solution: the loads exceed what the grid with the outage can carry; the
message says up to what fraction it solves and which bus collapses), failed (the solve failed for
another reason; the message says why).

Fallbacks (reported per run, in the fallbacks column/field):
  PFC      a power- or current-mode PFC whose controlled line is out, or whose control the outage
           makes impossible, is blocked (n_H = 0)
  DC/DC    --dcdc-fallback keep-ratio (default): a power-mode DC/DC converter that is the only
           tie of a section without a slack or droop bus keeps its base-case ratio: in that run it
           is in mode fixed at the ratio the base case solved, sets the section's voltage and
           carries the power the section needs instead of its set-point (of several around one
           section, the first in case order); --dcdc-fallback none: the outage is \"no voltage
           reference\"

Outages run in parallel; line outages start from the base case's solution (a failed warm start
is retried from the flat start), so the output is that of a sequential, flat-start run. A bar on
standard error shows the progress (a terminal only, never with --quiet).

Exit status: 0 the screen ran (whatever the outages' outcomes); 1 the case is invalid; 2 bad
usage; 3 the base case does not solve.

Example:
  hvdcflow contingency data/cigre_b4.toml --format csv";

/// The long help of `timeseries`.
pub const TIMESERIES: &str = "\
Profile (CSV): the first column is `step` (a label, copied unchanged); every other column is
`<element id>.<field>`, overriding that case-file field for the step: bus p_mw|p_pu (P buses),
p_set_mw|p_set_pu and v_set_pu (droop buses), v_pu (slack buses); pfc p_target_mw|p_target_pu
(power mode), i_target_ka (current mode) and n_h (fixed mode); dcdc p_mw|p_pu (power mode);
in_service (0|1) of any bus, line, pfc or dcdc. An empty cell keeps the case value.

Output (CSV, one row per step): step, converged, iterations, max_mismatch_pu, losses_mw, then
<bus>.v_pu, <bus>.p_mw; <line>.p_from_mw, <line>.p_to_mw, <line>.loading_percent;
<pfc>.n_h, <pfc>.p_mw, <pfc>.converter_mw, <pfc>.target_met; violations; error (empty on
success). A failed step has converged = false, empty state cells and its reason in error; the
run goes on.

Parts: every part writes the header unless --no-header, so parts concatenate with
  hvdcflow timeseries C P --steps 0..4380 -o a.csv; hvdcflow timeseries C P --steps 4380..8760 --no-header >> a.csv
or with `tail -n +2` on every part but the first.

Exit status: 0 every step converged; 1 the case or the profile is invalid (the message names the
line, the column and the value; nothing is solved); 2 bad usage; 3 some step failed (standard
error names them); 4 every step converged, but with --fail-on-violation some step violates a
voltage, current or rating limit.

Example:
  hvdcflow timeseries data/cigre_dcs3.toml data/cigre_dcs3_year.csv --output-dir results/";

/// The long help of `simulate`.
pub fn simulate() -> String {
    SIMULATE.to_string()
}

/// The long help of `smallsignal`.
pub fn smallsignal() -> String {
    SMALLSIGNAL.to_string()
}

/// `simulate`: the model, the scenario, the output and the exit statuses.
pub const SIMULATE: &str = "\
Examples:
  hvdcflow simulate data/cigre_dcs3.toml data/cigre_dcs3_pfc_step.toml -o step.csv --plot-dir out/
  hvdcflow simulate data/cigre_dcs3.toml data/cigre_dcs3_wind_drop.toml --output-dir out/

The averaged model starts from the case's power flow (its state derivative there is zero) and runs
through the scenario's events; the secondary layer re-runs the power flow at each dispatch event
(and every period_s) and dispatches the VSC references and the PFC's set-point, n_H,ff and droop
reference after delay_s. Dynamic parameters: the case's [dynamics] tables (docs/case-format.md).

Output: CSV (default) with t_s, then <bus>.v_pu, <bus>.p_mw (converter power into the grid),
<line>.p_from_mw, <line>.p_to_mw (from each end into the line), <pfc>.n_h, <pfc>.p_mw (through),
<pfc>.p_ref_mw, <pfc>.converter_mw; --format json: {columns, t_s, data, events}. --output-dir D:
simulation.csv and events.csv; --plot-dir D: SVG plots.

Exit status: 0 simulated; 1 the case or the scenario is invalid or not modelled (named); 2 bad
usage or an unwritable output; 3 the simulation failed (the power flow at a dispatch, the
integrator, or an unstable state: named with the time).";

/// `smallsignal`: what it reports.
pub const SMALLSIGNAL: &str = "\
Examples:
  hvdcflow smallsignal data/cigre_dcs3.toml
  hvdcflow smallsignal data/cigre_dcs3.toml --format json --settling 0.2 --overshoot 0.02

The averaged model is linearised at the case's power flow (analytic Jacobian by dual numbers,
checked against central finite differences): its modes (eigenvalue, frequency, damping ratio, the
states that take part most), and for each PFC in power-flow control the open-loop frequency
response of its power loop (the loop opened at the PI, the grid's dynamics included), with the gain
and phase margins (the smallest over all crossings). --settling tunes the PI on a reduced plant.

Exit status: 0 analysed; 1 the case is invalid or not modelled; 2 bad usage or an unwritable
output; 3 the power flow does not solve.";
