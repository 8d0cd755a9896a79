"""The time series from a DataFrame or a file: the CLI's output columns and values, failed steps,
profile errors with their fields, progress only when asked, and the GIL released."""

import threading
import time

import numpy as np
import pandas as pd
import pytest

import hvdcflow
from cli import run


@pytest.fixture(scope="module")
def year(data):
    return pd.read_csv(data / "cigre_dcs3_year.csv")


def test_the_year_matches_the_cli_bit_for_bit(dcs3, data, tmp_path):
    out = tmp_path / "part.csv"
    r = run("timeseries", data / "cigre_dcs3.toml", data / "cigre_dcs3_year.csv", "--steps", "0..600",
            "-o", out, "--quiet")
    assert r.returncode == 0, r.stderr
    cli = pd.read_csv(out, dtype={"step": str, "error": str}, keep_default_na=False, na_values=[""],
                      **hvdcflow._frames.EXACT_FLOATS)
    df = dcs3.timeseries(data / "cigre_dcs3_year.csv", steps=(0, 600))
    assert list(df.columns) == list(cli.columns)
    assert len(df) == 600
    for c in cli.columns:
        if cli[c].dtype != bool and pd.api.types.is_numeric_dtype(cli[c]):
            # (a column whose every value is a whole number reads back as integers)
            want = cli[c].to_numpy(dtype=float)
            assert np.array_equal(df[c].to_numpy(dtype=float, na_value=np.nan), want, equal_nan=True), c
        else:
            text = lambda s: [None if pd.isna(x) else str(x) for x in s]  # noqa: E731
            assert text(df[c]) == text(cli[c]), c


def test_a_dataframe_gives_what_the_file_gives(dcs3, data, year):
    a = dcs3.timeseries(year)
    b = dcs3.timeseries(data / "cigre_dcs3_year.csv")
    pd.testing.assert_frame_equal(a, b)
    assert len(a) == 8760 and a["converged"].all()
    assert a["SPDC-1.target_met"].all()
    loading = [c for c in a.columns if c.endswith(".loading_percent")]
    assert (a[loading] < 100).all().all()


def test_columns_and_dtypes(dcs3, year):
    df = dcs3.timeseries(year.head(10))
    head = ["step", "converged", "iterations", "max_mismatch_pu", "losses_mw"]
    assert list(df.columns[:5]) == head
    assert list(df.columns[-2:]) == ["violations", "error"]
    buses = [f"{b}.{f}" for b in dcs3.bus_ids for f in ("v_pu", "p_mw")]
    lines = [f"{l}.{f}" for l in dcs3.line_ids for f in ("p_from_mw", "p_to_mw", "loading_percent")]
    pfcs = [f"{p}.{f}" for p in dcs3.pfc_ids for f in ("n_h", "p_mw", "converter_mw", "target_met")]
    assert list(df.columns) == head + buses + lines + pfcs + ["violations", "error"]
    assert df["converged"].dtype == bool
    assert df["iterations"].dtype == np.int64
    assert str(df["violations"].dtype) == "Int64"
    assert str(df["SPDC-1.target_met"].dtype) == "boolean"
    assert df["Bb-B1.v_pu"].dtype == np.float64
    assert df["error"].isna().all()


def test_step_labels_keep_their_dtype(dcs3):
    prof = pd.DataFrame({"step": [10, 20, 30], "SPDC-1.p_target_pu": [0.3, 0.4, 0.5]})
    df = dcs3.timeseries(prof)
    assert df["step"].tolist() == [10, 20, 30] and df["step"].dtype == np.int64
    assert abs(df["SPDC-1.n_h"][2] - (-0.0019749)) < 5e-8
    # Without a step column the index labels the steps.
    idx = pd.DataFrame({"SPDC-1.p_target_pu": [0.4, 0.5]}, index=pd.Index(["a", "b"]))
    assert dcs3.timeseries(idx)["step"].tolist() == ["a", "b"]
    # A sub-range keeps its labels.
    part = dcs3.timeseries(prof, steps=(1, 3))
    assert part["step"].tolist() == [20, 30]


def test_nan_keeps_the_case_value(dcs3):
    prof = pd.DataFrame({"step": [0, 1], "Bb-C2.p_mw": [np.nan, 400.0]})
    df = dcs3.timeseries(prof)
    assert df["Bb-C2.p_mw"].tolist() == [450.0, 400.0]


def test_a_failed_step(dcs3):
    # Taking A1-B4 out while SPDC-1 controls leaves Bb-B2 and Bb-B4 floating: that step fails,
    # the run goes on.
    prof = pd.DataFrame({"step": [0, 1, 2], "A1-B4.in_service": [1, 0, 1]})
    df = dcs3.timeseries(prof)
    assert df["converged"].tolist() == [True, False, True]
    assert df["iterations"][1] == 0 and np.isnan(df["max_mismatch_pu"][1])
    assert np.isnan(df["Bb-B1.v_pu"][1]) and df["violations"].isna()[1]
    assert "invalid" in df["error"][1] and "Bb-B2" in df["error"][1]
    assert df["error"].isna()[0]


def test_profile_errors_have_fields(dcs3, tmp_path):
    with pytest.raises(hvdcflow.ProfileError) as e:
        dcs3.timeseries(pd.DataFrame({"step": [0], "Bb-Z.p_mw": [1.0]}))
    assert e.value.column == "Bb-Z.p_mw" and e.value.line == 1 and e.value.file == "<DataFrame>"
    with pytest.raises(hvdcflow.ProfileError) as e:
        dcs3.timeseries(pd.DataFrame({"step": [0, 1], "Bb-A1.v_pu": [1.0, 50.0]}))
    assert (e.value.line, e.value.column, e.value.value) == (3, "Bb-A1.v_pu", "50")
    bad = tmp_path / "bad.csv"
    bad.write_text("step,Bb-C2.p_mw\n0,abc\n")
    with pytest.raises(hvdcflow.ProfileError) as e:
        dcs3.timeseries(bad)
    assert (e.value.file, e.value.line, e.value.value) == (str(bad), 2, "abc")
    with pytest.raises(TypeError):
        dcs3.timeseries(pd.DataFrame({"step": [0], "Bb-C2.p_mw": ["x"]}))
    with pytest.raises(TypeError):
        dcs3.timeseries(42)


def test_progress_only_when_asked(dcs3, year, capfd):
    dcs3.timeseries(year.head(300))
    dcs3.sweep("SPDC-1", 0, 1, 5)
    assert capfd.readouterr().err == ""
    dcs3.timeseries(year.head(300), progress=True)
    assert "timeseries: 300/300 in" in capfd.readouterr().err
    dcs3.sweep("SPDC-1", 0, 1, 5, progress=True)
    assert "sweep: 5/5 in" in capfd.readouterr().err
    dcs3.place(progress=True)
    assert f"place: {2 * len(dcs3.line_ids)}/{2 * len(dcs3.line_ids)} in" in capfd.readouterr().err
    dcs3.contingency(progress=True)
    assert f"contingency: {len(dcs3.line_ids)}/{len(dcs3.line_ids)} in" in capfd.readouterr().err


def test_parallel_equals_sequential(dcs3, year):
    a = dcs3.timeseries(year.head(1000))
    b = dcs3.timeseries(year.head(1000), parallel=False)
    pd.testing.assert_frame_equal(a, b)


def test_the_gil_is_released(dcs3, year, tmp_path):
    """While one thread is inside a time series (read from a file, so the call is Rust from start
    to end but for building the DataFrame), another runs Python code at a good part of its free
    speed; if the call held the GIL, the other thread would run only in the few switch intervals
    (5 ms each) around it."""
    path = tmp_path / "years.csv"
    pd.concat([year] * 4, ignore_index=True).to_csv(path, index=False)
    dcs3.timeseries(path, steps=(0, 10))

    def spin(seconds):
        n, end = 0, time.perf_counter() + seconds
        while time.perf_counter() < end:
            n += 1
        return n

    free_rate = spin(0.2) / 0.2
    window = {}
    done = threading.Event()

    def work():
        t = time.perf_counter()
        dcs3.timeseries(path, parallel=False)
        window["seconds"] = time.perf_counter() - t
        done.set()

    t = threading.Thread(target=work)
    count = 0
    t.start()
    while not done.is_set():
        count += 1
        time.perf_counter()
    t.join()
    seconds = window["seconds"]
    assert seconds > 0.1, f"the call took {seconds:.3f} s: too short to tell"
    share = count / (free_rate * seconds)
    assert share > 0.2, f"the main thread ran at {share:.0%} of its free speed during the call"
