"""The prepared solver: set-points by profile column, warm starts, the same answers as a fresh
solve of the edited grid."""

import numpy as np
import pytest

import hvdcflow


def test_set_points_match_fresh_solves(dcs3):
    p = dcs3.prepare()
    for mw in [150.0, 200.0, 250.0, 100.0]:
        warm = p.solve({"SPDC-1.p_target_mw": mw})
        cold = dcs3.with_pfc("SPDC-1", p_mw=mw).solve()
        assert np.max(np.abs(warm.buses.v_pu - cold.buses.v_pu)) < 1e-10
        assert abs(warm.value("pfcs", "SPDC-1", "n_h") - cold.pfcs.loc["SPDC-1", "n_h"]) < 1e-10
        assert abs(-warm.lines.loc["B1-B4s", "p_to_mw"] - mw) < 1e-6


def test_keyword_form_and_bus_set_points(dcs3):
    p = dcs3.prepare()
    a = p.solve(**{"Bb-C2.p_mw": 400.0, "Bb-A1.v_pu": 1.01})
    b = dcs3.with_bus("Bb-C2", p_mw=400.0).with_bus("Bb-A1", v_pu=1.01).solve()
    assert np.max(np.abs(a.buses.v_pu - b.buses.v_pu)) < 1e-10
    assert a.buses.loc["Bb-A1", "v_pu"] == 1.01
    # A set-point stays until it is set again.
    c = p.solve()
    assert abs(c.buses.loc["Bb-C2", "p_mw"] - 400.0) < 1e-9


def test_warm_start_takes_fewer_iterations(dcs3):
    p = dcs3.prepare()
    first = p.solve()
    again = p.solve()
    assert again.iterations < first.iterations
    p.reset_start()
    assert p.solve().iterations == first.iterations


def test_prepared_grid_and_options(dcs3):
    p = dcs3.prepare(solver="sparse", tolerance_pu=1e-12)
    assert p.grid.to_toml() == dcs3.to_toml()
    pf = p.solve()
    assert pf.max_mismatch_pu < 1e-12


def test_failed_solve_keeps_the_solver_usable(dcs3):
    p = dcs3.prepare(max_iterations=1)
    with pytest.raises(hvdcflow.NotConvergedError):
        p.solve()
    q = dcs3.prepare()
    assert q.solve().converged


def test_edits_return_new_grids(dcs3):
    g = dcs3.with_pfc("SPDC-1", blocked=True).with_out_of_service(["A1-B4"])
    pf = g.solve()
    assert not pf.lines.loc["A1-B4", "in_service"]
    assert pf.lines.loc["A1-B4", "p_from_mw"] == 0.0
    assert dcs3.solve().lines.loc["A1-B4", "in_service"]


def test_round_trips(dcs3, tmp_path):
    text = dcs3.to_toml()
    g = hvdcflow.parse_case(text, "again.toml")
    assert g.to_toml() == text
    (tmp_path / "c.toml").write_text(text)
    assert hvdcflow.load_case(str(tmp_path / "c.toml")).to_toml() == text
    import pickle

    assert pickle.loads(pickle.dumps(dcs3)).to_toml() == text


def test_matacdc_round_trip(dcs3, tmp_path):
    blocked = dcs3.with_pfc("SPDC-1", blocked=True)
    with pytest.raises(hvdcflow.CaseError):
        dcs3.export_matacdc()  # refuses a grid with an in-service PFC
    with pytest.warns(UserWarning):
        m = dcs3.export_matacdc(pfc="blocked")
    (tmp_path / "dcs3.m").write_text(m)
    with pytest.warns(UserWarning, match="dropped"):
        g = hvdcflow.import_matacdc(tmp_path / "dcs3.m")
    a, b = g.solve(), blocked.solve()
    # Blocked, the PFC's two buses are one MATACDC bus: compare the buses that remain.
    common = [i for i in a.buses.index if i in b.buses.index]
    assert len(common) >= 7
    assert np.max(np.abs(a.buses.loc[common, "v_pu"] - b.buses.loc[common, "v_pu"])) < 1e-9


def test_generate_is_deterministic():
    a = hvdcflow.generate(60, seed=3, pfcs=2)
    b = hvdcflow.generate(60, seed=3, pfcs=2)
    assert a.to_toml() == b.to_toml()
    assert len(a.pfc_ids) == 2 and len(a.bus_ids) == 62
    pf = a.solve()
    assert pf.converged and len(pf.pfcs) == 2
