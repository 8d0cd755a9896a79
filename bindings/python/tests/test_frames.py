"""Every DataFrame of a PowerFlow: its columns are the CLI's CSV columns (render's column lists,
the same names in the same order), its index is the element id, its dtypes are fixed whatever the
data, and its values are those of the CLI's JSON document."""

import json
import math

import numpy as np
import pandas as pd
import pytest

import hvdcflow
from hvdcflow import _native

TEXT = "text"
# The dtypes the package promises, column by column (text: object or pandas' str).
DTYPES = {
    "buses": {
        "id": TEXT, "type": TEXT, "v_pu": "float64", "v_kv": "float64", "p_pu": "float64",
        "p_mw": "float64", "island": "Int64", "in_service": "bool",
    },
    "lines": {
        "id": TEXT, "from": TEXT, "to": TEXT, "p_from_pu": "float64", "p_to_pu": "float64",
        "p_from_mw": "float64", "p_to_mw": "float64", "loss_pu": "float64", "loss_mw": "float64",
        "i_ka": "float64", "loading_percent": "float64", "in_service": "bool",
    },
    "pfcs": {
        "id": TEXT, "mode": TEXT, "input": TEXT, "output": TEXT, "n_h": "float64",
        "dv_kv": "float64", "p_pu": "float64", "p_mw": "float64", "converter_mw": "float64",
        "line": TEXT, "at": TEXT, "p_target_pu": "float64", "p_line_pu": "float64",
        "i_target_ka": "float64", "i_line_ka": "float64", "target_met": "boolean",
        "at_limit": TEXT, "in_service": "bool",
    },
    "dcdcs": {
        "id": TEXT, "mode": TEXT, "input": TEXT, "output": TEXT, "ratio": "float64",
        "v_in_kv": "float64", "v_out_kv": "float64", "p_mw": "float64", "p_set_mw": "float64",
        "loading_percent": "float64", "target_met": "boolean", "at_limit": TEXT,
        "in_service": "bool",
    },
    "islands": {
        "island": "int64", "buses": "int64", "base_voltage_kv": "float64", "losses_mw": "float64",
        "slack_p_mw": "float64", "dcdc_in_mw": "float64", "reference": TEXT,
        "droop_p_mw": "float64",
    },
    "violations": {
        "element": TEXT, "id": TEXT, "quantity": TEXT, "value": "float64", "limit": "float64",
    },
}
INDEX = {"buses": "id", "lines": "id", "pfcs": "id", "dcdcs": "id", "islands": "island",
         "violations": None}


def is_text(dtype):
    return dtype == object or pd.api.types.is_string_dtype(dtype)


def check_table(pf, name):
    df = getattr(pf, name)
    assert isinstance(df, pd.DataFrame)
    header = _native._csv_header(name).split(",")
    assert list(DTYPES[name]) == header, "the test's list is render's"
    full = df.reset_index() if INDEX[name] else df
    assert list(full.columns) == header
    if INDEX[name]:
        assert df.index.name == INDEX[name]
    else:
        assert isinstance(df.index, pd.RangeIndex)
    for col, want in DTYPES[name].items():
        got = full[col].dtype
        if want == TEXT:
            assert is_text(got), f"{name}.{col}: {got}"
        else:
            assert str(got) == want, f"{name}.{col}: {got}, expected {want}"
    return df


# Cases that between them fill every table: DCS3 (a PFC), CIGRE B4 (DC/DC converters, three
# islands), DCS3 overloaded (a violation), DCS3 with a bus out (an absent island number), and empty
# tables (no PFC, no DC/DC, no violation).
@pytest.fixture(scope="module")
def cases(dcs3, data):
    return {
        "dcs3": dcs3.solve(),
        "b4": hvdcflow.load_case(data / "cigre_b4.toml").solve(),
        "overloaded": dcs3.with_bus("Bb-C2", p_mw=2000).solve(),
        "bus_out": dcs3.with_out_of_service(["Bb-E1"]).solve(),
        "blocked_b4": hvdcflow.load_case(data / "cigre_b4.toml").solve(),
    }


@pytest.mark.parametrize("name", list(DTYPES))
@pytest.mark.parametrize("case", ["dcs3", "b4", "overloaded", "bus_out"])
def test_columns_index_and_dtypes(cases, name, case):
    check_table(cases[case], name)


def test_tables_are_filled_where_expected(cases):
    assert len(cases["b4"].dcdcs) > 0 and len(cases["b4"].islands) == 3
    assert len(cases["overloaded"].violations) > 0
    assert len(cases["dcs3"].dcdcs) == 0 and len(cases["dcs3"].violations) == 0
    assert cases["bus_out"].buses["island"].isna().sum() == 1
    assert not cases["bus_out"].buses.loc["Bb-E1", "in_service"]


@pytest.mark.parametrize("case", ["dcs3", "b4", "overloaded", "bus_out"])
def test_values_are_the_json_documents(cases, case):
    pf = cases[case]
    doc = pf.to_dict()
    assert doc == json.loads(pf.to_json())
    assert doc["exit_status"] == 0 and doc["converged"] is True
    for name in DTYPES:
        df = getattr(pf, name)
        full = df.reset_index() if INDEX[name] else df
        rows = doc[name]
        assert len(rows) == len(full)
        for row, (_, r) in zip(rows, full.iterrows()):
            for key, want in row.items():
                got = r[key]
                if want is None:
                    assert got is None or got is pd.NA or (isinstance(got, float) and math.isnan(got)), (name, key, got)
                elif isinstance(want, bool):
                    assert bool(got) == want, (name, key)
                elif isinstance(want, (int, float)):
                    assert float(got) == float(want), (name, key, got, want)
                else:
                    assert got == want, (name, key)


def test_scalars(cases):
    pf = cases["dcs3"]
    doc = pf.to_dict()
    assert pf.iterations == doc["iterations"] == 3
    assert pf.max_mismatch_pu == doc["max_mismatch_pu"]
    assert pf.losses_mw == doc["losses_mw"]
    assert abs(pf.losses_mw - 9.8066) < 1e-4
    assert pf.mismatch_history_pu == doc["mismatch_history_pu"]
    assert doc["bases"] == {"power_mw": 500.0, "voltage_kv": 800.0, "configuration": "bipolar"}
    assert "_mw" in doc["units"]
    assert pf.value("pfcs", "SPDC-1", "n_h") == pf.pfcs.loc["SPDC-1", "n_h"]
    assert pf.value("buses", "Bb-B1", "v_pu") == pf.buses.loc["Bb-B1", "v_pu"]
    with pytest.raises(KeyError):
        pf.value("pfcs", "nope", "n_h")
    with pytest.raises(KeyError):
        pf.value("pfcs", "SPDC-1", "nope")
    assert "SPDC-1" in pf.to_text()


def test_frames_are_built_once(cases):
    pf = cases["dcs3"]
    assert pf.buses is pf.buses


def test_slicing_gives_plain_frames(cases):
    df = cases["dcs3"].buses
    assert type(df[["v_pu"]]) is pd.DataFrame
    assert np.allclose(df["v_kv"], df["v_pu"] * 800.0)


def test_the_fast_constructor_gives_pandas_own_frame(dcs3, data, monkeypatch):
    """The tables are made from pandas' blocks directly; they equal what pandas' general
    constructor makes of the same columns, for every table of every case above."""
    from hvdcflow import _frames

    seen = []
    fast = _frames.table

    def both(keys, columns, dtypes, index):
        a = fast(keys, columns, dtypes, index)
        b = fast(keys, columns, dtypes, index, fast=False)
        pd.testing.assert_frame_equal(a, b, check_frame_type=True)
        assert [str(d) for d in a.dtypes] == [str(d) for d in b.dtypes]
        seen.append(len(a))
        return a

    monkeypatch.setattr(_frames, "table", both)
    grids = [dcs3, hvdcflow.load_case(data / "cigre_b4.toml"), dcs3.with_bus("Bb-C2", p_mw=2000),
             dcs3.with_out_of_service(["Bb-E1"])]
    for g in grids:
        pf = g.solve()
        for name in DTYPES:
            getattr(pf, name)
    assert len(seen) == 6 * len(grids) and 0 in seen and max(seen) >= 8


def test_renaming_one_index_leaves_the_next_table_alone(dcs3):
    p = dcs3.prepare()
    a = p.solve().buses
    a.index.name = "bus"
    a.columns.name = "quantity"
    b = p.solve().buses
    assert b.index.name == "id" and b.columns.name is None
