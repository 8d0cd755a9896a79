"""The studies from Python: DataFrames with the CLI's CSV columns and values."""

import io

import numpy as np
import pandas as pd
import pytest

import hvdcflow
from cli import run

from test_paper import REDISPATCH_NH, TABLE3_NH


def cli_csv(*args):
    out = run(*args)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_sweep_matches_the_cli(dcs3, data):
    df = dcs3.sweep("SPDC-1", 0.0, 1.0, 11)
    text = cli_csv("sweep", data / "cigre_dcs3.toml", "--pfc", "SPDC-1", "--from", 0, "--to", 1,
                   "--steps", 11, "--format", "csv", "--quiet")
    assert list(df.columns) == text.splitlines()[0].split(",")
    cli = hvdcflow._frames.read_csv(text, ["at_limit", "worst_line", "error"])
    pd.testing.assert_frame_equal(df, cli)


def test_sweep_values(dcs3):
    df = dcs3.sweep("SPDC-1", 0.4, 0.5, 2)
    assert df["p_target_pu"].tolist() == [0.4, 0.5]
    assert df["converged"].all()
    assert abs(df["n_h"][0] - REDISPATCH_NH) < 5e-8
    assert abs(df["n_h"][1] - TABLE3_NH) < 5e-8
    assert "B1-B4s.loading_percent" in df.columns
    assert df["converged"].dtype == bool and df["iterations"].dtype == np.int64


def test_sweep_quantities(dcs3):
    mw = dcs3.sweep("SPDC-1", 200.0, 250.0, 2, quantity="p_mw")
    assert list(mw.columns)[0] == "p_target_mw"
    assert abs(mw["n_h"][1] - TABLE3_NH) < 5e-8
    fixed = dcs3.with_pfc("SPDC-1", n_h=0.0).sweep("SPDC-1", 0.0, 0.001, 3, quantity="n_h")
    assert list(fixed.columns)[0] == "n_h_set"
    assert fixed["n_h"].tolist() == [0.0, 0.0005, 0.001]
    with pytest.raises(ValueError):
        dcs3.sweep("SPDC-1", 0, 1, 3, quantity="volts")
    with pytest.raises(ValueError):
        dcs3.sweep("nope", 0, 1, 3)


def test_contingency(dcs3, data):
    df = dcs3.contingency()
    text = cli_csv("contingency", data / "cigre_dcs3.toml", "--format", "csv", "--quiet")
    assert list(df.columns) == text.splitlines()[0].split(",")
    assert len(df) == len(text.splitlines()) - 1 == 2 * len(dcs3.line_ids)
    assert set(df["run"]) == {"blocked", "controlling"}
    cli = hvdcflow._frames.read_csv(text, ["element", "id", "run", "outcome", "worst_line", "fallbacks", "error"])
    pd.testing.assert_frame_equal(df, cli)


def test_contingency_converters(data):
    b4 = hvdcflow.load_case(data / "cigre_b4.toml")
    lines_only = b4.contingency()
    with_converters = b4.contingency(converters=True)
    assert len(with_converters) > len(lines_only)
    assert set(with_converters["element"]) == {"line", "bus"}


def test_place(dcs3, data):
    df = dcs3.place(shift_mw=50.0)
    text = cli_csv("place", data / "cigre_dcs3.toml", "--format", "csv", "--quiet")
    assert list(df.columns) == text.splitlines()[0].split(",")
    cli = hvdcflow._frames.read_csv(text, ["line", "end", "new_bus", "note"])
    pd.testing.assert_frame_equal(df, cli)
    assert df["rank"].tolist() == list(range(1, len(df) + 1))
    only = dcs3.place(lines=["A1-C2"])
    assert set(only["line"]) == {"A1-C2"}
