"""Benchmarks of the Python package (figures for the README): run from the repository root with
the package installed (`pip install ./bindings/python`), after `cargo build --release`:

    python bindings/python/bench.py              # everything
    python bindings/python/bench.py --no-pandapower

1. DCS3 `Prepared.solve()` per call: without set-points, with one set-point, and with the
   DataFrames read (`.pfcs`; `.buses`, `.lines`, `.pfcs`); `Grid.solve()` one-shot.
2. The 8,760-step DCS3 year: `Grid.timeseries(DataFrame)` and `Grid.timeseries(path)` against the
   CLI's `hvdcflow timeseries data/cigre_dcs3.toml data/cigre_dcs3_year.csv -o FILE` (wall time of
   the process, which also parses the files and writes the CSV).
3. The same year in pandapower (3.x, SPDC-1 blocked: Bb-B4 and Bb-B4s are one bus, since
   pandapower has no series DC power flow controller): `pandapower.timeseries.run_timeseries` with
   `ConstControl`s on the DC loads (numba when installed), measured on a part of the year and
   scaled, and a bare loop of `runpp(net, init="results")`; the hvdcflow blocked year beside it,
   and the largest voltage difference between the two on the steps both ran.

Each figure is the median of several runs (`--repeat`); timings are noisy on a shared machine.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np
import pandas as pd

import hvdcflow

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE = ROOT / "data" / "cigre_dcs3.toml"
YEAR = ROOT / "data" / "cigre_dcs3_year.csv"


def per_call(f, n: int, repeat: int) -> float:
    """Median over `repeat` runs of the time per call of `n` calls, seconds."""
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(n):
            f()
        runs.append((time.perf_counter() - t) / n)
    return statistics.median(runs)


def once(f, repeat: int) -> float:
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        runs.append(time.perf_counter() - t)
    return statistics.median(runs)


def row(what: str, seconds: float) -> None:
    if seconds < 1e-3:
        print(f"| {what} | {seconds * 1e6:.1f} µs |")
    elif seconds < 10:
        print(f"| {what} | {seconds * 1e3:.1f} ms |")
    else:
        print(f"| {what} | {seconds:.0f} s |")


def bench_solve(repeat: int) -> None:
    grid = hvdcflow.load_case(CASE)
    p = grid.prepare()
    p.solve()
    row("DCS3 `Prepared.solve()` (no set-point)", per_call(p.solve, 20000, repeat))
    k = [0]

    def one_set_point():
        k[0] ^= 1
        p.solve({"SPDC-1.p_target_mw": 200.0 + k[0]})

    row("DCS3 `Prepared.solve({'SPDC-1.p_target_mw': x})`", per_call(one_set_point, 20000, repeat))
    row("DCS3 `Prepared.solve().pfcs` (one DataFrame)", per_call(lambda: p.solve().pfcs, 2000, repeat))

    def three():
        pf = p.solve()
        pf.buses, pf.lines, pf.pfcs

    row("DCS3 `Prepared.solve()` + `.buses`, `.lines`, `.pfcs`", per_call(three, 1000, repeat))
    row("DCS3 `Grid.solve()` (one-shot)", per_call(grid.solve, 10000, repeat))
    row("DCS3 `Grid.solve().pfcs`", per_call(lambda: grid.solve().pfcs, 2000, repeat))


def cli_binary() -> pathlib.Path:
    b = ROOT / "target" / "release" / "hvdcflow"
    if not b.exists():
        sys.exit("build the CLI first: cargo build --release")
    return b


def bench_year(repeat: int) -> pd.DataFrame:
    grid = hvdcflow.load_case(CASE)
    profile = pd.read_csv(YEAR)
    grid.timeseries(profile)
    row("the 8,760-step year, `Grid.timeseries(DataFrame)`", once(lambda: grid.timeseries(profile), repeat))
    row("the 8,760-step year, `Grid.timeseries(path)`", once(lambda: grid.timeseries(YEAR), repeat))
    row(
        "the same from the file, read with `pd.read_csv` first",
        once(lambda: grid.timeseries(pd.read_csv(YEAR)), repeat),
    )
    binary = cli_binary()
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "year.csv"
        cmd = [str(binary), "timeseries", str(CASE), str(YEAR), "-o", str(out), "--quiet"]
        subprocess.run(cmd, check=True)
        row("the 8,760-step year, CLI `hvdcflow timeseries ... -o FILE` (process wall time)",
            once(lambda: subprocess.run(cmd, check=True), repeat))
    blocked = grid.with_pfc("SPDC-1", blocked=True)
    prof_blocked = profile.drop(columns=["SPDC-1.p_target_pu"])
    row("the year with SPDC-1 blocked, `Grid.timeseries(DataFrame)`",
        once(lambda: blocked.timeseries(prof_blocked), repeat))
    return blocked.timeseries(prof_blocked)


def dcs3_blocked_pandapower():
    """DCS3 with SPDC-1 blocked as a pandapower 3 net: one DC bus per hvdcflow bus (Bb-B4s merged
    into Bb-B4), lines with the loop resistance (2 conductors) on the 800 kV pole-to-pole base, the
    slack Bb-A1 as a VSC in DC vm_pu control, the other injections as DC loads."""
    import pandapower as pp
    import tomllib

    case = tomllib.loads(CASE.read_text())
    net = pp.create_empty_network(sn_mva=case["grid"]["base_power_mw"])
    vn = case["grid"]["base_voltage_kv"]
    ac0 = pp.create_bus(net, 380)
    pp.create_ext_grid(net, ac0)
    ac1 = pp.create_bus(net, 380)
    pp.create_line_from_parameters(net, ac0, ac1, 10, 0.01, 0.1, 0, 10)
    merge = {"Bb-B4s": "Bb-B4"}
    dc = {}
    loads = {}
    for b in case["bus"]:
        if b["id"] in merge:
            continue
        dc[b["id"]] = pp.create_bus_dc(net, vn, name=b["id"])
        if b["type"] == "slack":
            pp.create_vsc(net, ac1, dc[b["id"]], r_ohm=0.1, x_ohm=1.0, r_dc_ohm=0.1,
                          control_mode_ac="q_mvar", control_value_ac=0.0,
                          control_mode_dc="vm_pu", control_value_dc=b["v_pu"])
        else:
            loads[b["id"]] = pp.create_load_dc(net, dc[b["id"]], p_dc_mw=-b.get("p_mw", 0.0))
    for line in case["line"]:
        f, t = merge.get(line["from"], line["from"]), merge.get(line["to"], line["to"])
        pp.create_line_dc_from_parameters(
            net, dc[f], dc[t], line["length_km"], 2 * line["r_ohm_per_km"], line["rated_current_ka"],
            parallel=line.get("circuits", 1), name=line["id"],
        )
    return net, dc, loads


def bench_pandapower(hv_year: pd.DataFrame, steps: int, repeat: int) -> None:
    import pandapower as pp
    from pandapower.control import ConstControl
    from pandapower.timeseries import DFData, OutputWriter, run_timeseries

    warnings.filterwarnings("ignore")
    try:
        import numba  # noqa: F401

        numba_on = True
    except ImportError:
        numba_on = False
    profile = pd.read_csv(YEAR).iloc[:steps]
    net, dc, loads = dcs3_blocked_pandapower()
    cols = [c for c in profile.columns if c.endswith(".p_mw")]
    data = pd.DataFrame({c: -profile[c].to_numpy() for c in cols})
    ds = DFData(data)
    for c in cols:
        bus = c.split(".")[0]
        ConstControl(net, element="load_dc", variable="p_dc_mw", element_index=[loads[bus]],
                     data_source=ds, profile_name=[c])
    # Warm-up (numba compiles on the first run), then the timed run.
    run_timeseries(net, time_steps=range(2), verbose=False, numba=numba_on, tolerance_mva=1e-9)
    ow = OutputWriter(net, time_steps=range(steps), output_path=None, log_variables=[("res_bus_dc", "vm_pu")])
    t = once(lambda: run_timeseries(net, time_steps=range(steps), verbose=False, numba=numba_on,
                                    tolerance_mva=1e-9), 1)
    row(f"pandapower `run_timeseries` (ConstControl, numba={numba_on}), {steps} steps scaled to 8,760",
        t * 8760 / steps)
    vm = ow.output["res_bus_dc.vm_pu"]
    ids = [net.bus_dc.name[i] for i in vm.columns]
    hv = np.column_stack([hv_year[f"{b}.v_pu"].to_numpy()[:steps] for b in ids])
    print(f"| largest |V| difference, hvdcflow vs pandapower, {steps} steps blocked | {np.abs(vm.to_numpy() - hv).max():.1e} pu |")

    net2, dc2, loads2 = dcs3_blocked_pandapower()
    values = {c: -profile[c].to_numpy() for c in cols}

    pp.runpp(net2, numba=numba_on, tolerance_mva=1e-9)  # warm-up

    def loop():
        for k in range(steps):
            for c in cols:
                net2.load_dc.at[loads2[c.split(".")[0]], "p_dc_mw"] = values[c][k]
            pp.runpp(net2, init="results", numba=numba_on, tolerance_mva=1e-9)

    row(f"pandapower bare `runpp(init='results')` loop, {steps} steps scaled to 8,760",
        once(loop, 1) * 8760 / steps)


def main() -> None:
    ap = argparse.ArgumentParser(description="hvdcflow Python benchmarks")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-pandapower", action="store_true")
    ap.add_argument("--pandapower-steps", type=int, default=200)
    a = ap.parse_args()
    print("| benchmark | median |\n|---|---|")
    bench_solve(a.repeat)
    hv = bench_year(a.repeat)
    if not a.no_pandapower:
        bench_pandapower(hv, a.pandapower_steps, a.repeat)


if __name__ == "__main__":
    main()
