"""Monte-Carlo of wind scenarios for CIGRE DCS3 on Dask: thousands of profiles, one task per chunk
of scenarios, the grid sent to the workers once.

Each scenario is `hours` hourly steps of wind at the two farms (Bb-C2, 450 MW; Bb-D1, 950 MW): a
hub-height wind speed ``mu + sigma * z`` with ``z`` a standard AR(1) process (lag-one correlation
0.97 per hour, the farms correlated 0.85), turned into power by a power curve (cut-in 3.5 m/s,
cubic to rated at 12.5 m/s, cut-out 25 m/s, 0.95 availability), the loads at their case values,
and SPDC-1 holding ``clamp((|P_B2| + 0.2 P_wind) / 500 MW, 0.3, 0.9)`` pu (the rule of the
shipped year, data/cigre_dcs3_year.csv). A task makes its scenarios' profiles (seeded by scenario
number, so the result does not depend on the chunking or the cluster), solves them all in one
``Grid.timeseries`` call (parallel inside, without the GIL) and returns one row per scenario:
the worst line loading, the energy lost, the hours with a violation, the hours SPDC-1 met its
target, and the failed steps.

    python dcs3_montecarlo.py                        # a LocalCluster on this machine
    python dcs3_montecarlo.py --scheduler scheduler:8786 --scenarios 20000 --chunk 500

With ``--scheduler`` the same script runs on a real cluster (``Client("scheduler:8786")``); the
workers need hvdcflow installed (``pip install ./bindings/python``). For Slurm or GNU parallel
without Dask, the CLI's ``hvdcflow timeseries CASE PROFILE --steps A..B`` splits one profile.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
import pandas as pd

import hvdcflow

CASE = pathlib.Path(__file__).resolve().parents[3] / "data" / "cigre_dcs3.toml"
FARMS = {"Bb-C2": 450.0, "Bb-D1": 950.0}
LOAD_B2_MW = 200.0
BASE_MW = 500.0


def power_curve(speed_m_s: np.ndarray) -> np.ndarray:
    """Per unit of installed power: 0 below 3.5 m/s and above 25 m/s, cubic to 1 at 12.5 m/s."""
    cut_in, rated, cut_out = 3.5, 12.5, 25.0
    p = np.clip((speed_m_s**3 - cut_in**3) / (rated**3 - cut_in**3), 0.0, 1.0)
    p[(speed_m_s < cut_in) | (speed_m_s > cut_out)] = 0.0
    return 0.95 * p


def scenario_profile(scenario: int, hours: int, seed: int = 2025) -> pd.DataFrame:
    """The profile of one scenario: columns Bb-C2.p_mw, Bb-D1.p_mw and SPDC-1.p_target_pu."""
    rng = np.random.default_rng([seed, scenario])
    rho, share = 0.97, 0.85
    mu = rng.uniform(7.5, 11.5)  # the scenario's mean wind speed, m/s
    z = np.zeros((hours, 3))
    e = rng.standard_normal((hours, 3))
    z[0] = e[0]
    for t in range(1, hours):
        z[t] = rho * z[t - 1] + np.sqrt(1 - rho**2) * e[t]
    common = z[:, 0]
    cols = {}
    wind = np.zeros(hours)
    for k, (bus, mw) in enumerate(FARMS.items(), start=1):
        zk = np.sqrt(share) * common + np.sqrt(1 - share) * z[:, k]
        p = mw * power_curve(np.maximum(mu + 3.6 * zk, 0.0))
        cols[f"{bus}.p_mw"] = p
        wind += p
    cols["SPDC-1.p_target_pu"] = np.clip((LOAD_B2_MW + 0.2 * wind) / BASE_MW, 0.3, 0.9)
    return pd.DataFrame(cols)


def run_chunk(grid: hvdcflow.Grid, scenarios: list, hours: int, seed: int = 2025) -> pd.DataFrame:
    """Solves the scenarios of one chunk in one time-series call; one summary row per scenario."""
    profile = pd.concat([scenario_profile(s, hours, seed) for s in scenarios], ignore_index=True)
    profile.insert(0, "step", np.arange(len(profile)))
    ts = grid.timeseries(profile)
    ts["scenario"] = np.repeat(scenarios, hours)
    loading = [c for c in ts.columns if c.endswith(".loading_percent")]
    ts["worst_loading_percent"] = ts[loading].max(axis=1)
    by = ts.groupby("scenario")
    return pd.DataFrame(
        {
            "worst_loading_percent": by["worst_loading_percent"].max(),
            "losses_mwh": by["losses_mw"].sum(),
            "hours_with_violation": by["violations"].apply(lambda v: int((v.fillna(0) > 0).sum())),
            "hours_target_met": by["SPDC-1.target_met"].apply(lambda v: int(v.fillna(False).sum())),
            "failed_steps": by["converged"].apply(lambda c: int((~c).sum())),
            "n_h_min": by["SPDC-1.n_h"].min(),
            "n_h_max": by["SPDC-1.n_h"].max(),
        }
    )


def run(client, grid: hvdcflow.Grid, scenarios: int, chunk: int, hours: int, seed: int = 2025) -> pd.DataFrame:
    """Runs `scenarios` scenarios on the Dask `client`, `chunk` per task; the grid is scattered
    (sent) to the workers once and every task gets it by reference."""
    grid_on_workers = client.scatter(grid, broadcast=True, hash=False)
    ids = list(range(scenarios))
    futures = [
        client.submit(run_chunk, grid_on_workers, ids[k : k + chunk], hours, seed, pure=False)
        for k in range(0, scenarios, chunk)
    ]
    return pd.concat(client.gather(futures)).sort_index()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scheduler", help="address of a Dask scheduler (default: a LocalCluster)")
    ap.add_argument("--scenarios", type=int, default=2000)
    ap.add_argument("--chunk", type=int, default=100, help="scenarios per task")
    ap.add_argument("--hours", type=int, default=24, help="steps per scenario")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster workers")
    ap.add_argument("--case", default=str(CASE))
    a = ap.parse_args(argv)
    from dask.distributed import Client, LocalCluster

    grid = hvdcflow.load_case(a.case)
    if a.scheduler:
        client = Client(a.scheduler)
    else:
        client = Client(LocalCluster(n_workers=a.workers, threads_per_worker=1))
    with client:
        t = time.perf_counter()
        res = run(client, grid, a.scenarios, a.chunk, a.hours)
        dt = time.perf_counter() - t
    steps = a.scenarios * a.hours
    print(f"{a.scenarios} scenarios x {a.hours} h = {steps} power flows in {dt:.1f} s "
          f"({steps / dt:,.0f} per second)")
    print(res.describe().T[["mean", "min", "50%", "max"]].to_string())
    print(f"scenarios with a violation: {(res.hours_with_violation > 0).mean():.1%}; "
          f"failed steps: {int(res.failed_steps.sum())}")


if __name__ == "__main__":
    main()
