"""Errors are exceptions with fields."""

import pytest

import hvdcflow

GOOD = """
[grid]
base_power_mw = 500.0
base_voltage_kv = 800.0
configuration = "bipolar"

[[bus]]
id = "S"
type = "slack"
v_pu = 1.0

[[bus]]
id = "A"
type = "p"
p_mw = -100.0

[[line]]
id = "S-A"
from = "S"
to = "A"
r_ohm_per_km = 0.0114
length_km = 100.0
"""


def test_hierarchy():
    for cls in (hvdcflow.CaseError, hvdcflow.ValidationError, hvdcflow.SolveError,
                hvdcflow.ProfileError, hvdcflow.SetPointError):
        assert issubclass(cls, hvdcflow.HvdcflowError)
    assert issubclass(hvdcflow.NotConvergedError, hvdcflow.SolveError)


def test_good_case_parses():
    g = hvdcflow.parse_case(GOOD, "good.toml")
    assert g.bus_ids == ["S", "A"] and g.line_ids == ["S-A"]


def test_unknown_key_has_file_line_and_key():
    text = GOOD.replace('r_ohm_per_km = 0.0114', 'r_ohm_per_kn = 0.0114')
    with pytest.raises(hvdcflow.CaseError) as e:
        hvdcflow.parse_case(text, "typo.toml")
    err = e.value
    assert err.file == "typo.toml"
    assert err.line == text.splitlines().index("r_ohm_per_kn = 0.0114") + 1
    assert err.key == "r_ohm_per_kn"
    assert err.element == 'line "S-A"'
    assert "typo.toml" in str(err) and err.message == str(err)


def test_invalid_value_names_element_id_and_key():
    text = GOOD.replace("r_ohm_per_km = 0.0114", "r_ohm_per_km = -1.0")
    with pytest.raises(hvdcflow.CaseError) as e:
        hvdcflow.parse_case(text, "neg.toml")
    assert (e.value.file, e.value.id, e.value.key) == ("neg.toml", "S-A", "r_ohm_per_km")
    assert e.value.element == 'line "S-A"'


def test_missing_file():
    with pytest.raises(hvdcflow.CaseError) as e:
        hvdcflow.load_case("no/such/case.toml")
    assert e.value.file == "no/such/case.toml" and e.value.line is None


def test_validation_error_fields(dcs3):
    with pytest.raises(hvdcflow.ValidationError) as e:
        dcs3.with_pfc("SPDC-9", blocked=True)
    assert (e.value.element, e.value.id) == ("pfc", "SPDC-9")
    with pytest.raises(hvdcflow.ValidationError) as e:
        dcs3.with_bus("Bb-A1", p_mw=10.0)
    assert (e.value.element, e.value.id, e.value.field) == ("bus", "Bb-A1", "p_mw")
    with pytest.raises(hvdcflow.ValidationError) as e:
        dcs3.with_pfc("SPDC-1", n_h=5.0)
    assert (e.value.element, e.value.id, e.value.field) == ("pfc", "SPDC-1", "n_h")


def test_argument_errors(dcs3):
    with pytest.raises(TypeError):
        dcs3.with_pfc("SPDC-1")
    with pytest.raises(TypeError):
        dcs3.with_pfc("SPDC-1", p_mw=1.0, p_pu=0.1)
    with pytest.raises(KeyError):
        dcs3.with_bus("nope", p_mw=1.0)
    with pytest.raises(KeyError):
        dcs3.with_out_of_service(["nope"])
    with pytest.raises(ValueError):
        dcs3.solve(solver="fast")
    with pytest.raises(ValueError):
        dcs3.solve(tolerance_pu=1.0)


def test_not_converged_carries_history_and_last_iterate(dcs3):
    with pytest.raises(hvdcflow.NotConvergedError) as e:
        dcs3.solve(max_iterations=1)
    err = e.value
    assert isinstance(err, hvdcflow.SolveError)
    assert err.kind == "not_converged"
    assert err.iterations == 1
    assert len(err.mismatch_history_pu) == 2 and err.mismatch_history_pu[1] < err.mismatch_history_pu[0]
    assert set(err.last_iterate["buses"]) == set(dcs3.bus_ids)
    assert set(err.last_iterate["pfcs"]) == {"SPDC-1"}
    assert err.last_iterate["buses"]["Bb-A1"] == 1.0
    assert err.worst_equation and "bus" in err.worst_equation


def test_strict_limits_target_out_of_reach(data):
    # Table III needs n_H = -0.0019749; allow only +-0.001 (as tests/solver/limits.rs does).
    text = (data / "cigre_dcs3.toml").read_text()
    text = text.replace("n_h = 0.0                        # initial guess", "n_h = 0.0\nn_h_max = 0.001")
    grid = hvdcflow.parse_case(text, "limited.toml")
    with pytest.raises(hvdcflow.SolveError) as e:
        grid.solve(strict_limits=True)
    assert e.value.kind == "target_out_of_reach"
    assert not isinstance(e.value, hvdcflow.NotConvergedError)
    assert "SPDC-1" in str(e.value)
    # Without strict limits the PFC is held at its limit and the target reported as not met.
    pf = grid.solve()
    assert pf.pfcs.loc["SPDC-1", "target_met"] == False  # noqa: E712 (a pandas boolean)
    assert pf.pfcs.loc["SPDC-1", "at_limit"] == "n_h_min"
    assert abs(pf.pfcs.loc["SPDC-1", "n_h"] + 0.001) < 1e-12


def test_set_point_errors(dcs3):
    p = dcs3.prepare()
    with pytest.raises(hvdcflow.ProfileError) as e:
        p.solve({"Bb-Z9.p_mw": 1.0})
    assert e.value.column == "Bb-Z9.p_mw"
    with pytest.raises(hvdcflow.ProfileError):
        p.solve({"Bb-A1.p_mw": 1.0})  # a slack bus has no p_mw
    with pytest.raises(hvdcflow.SetPointError) as e:
        p.solve({"A1-B4.in_service": 0})
    assert e.value.element == "A1-B4.in_service"
    with pytest.raises(hvdcflow.SetPointError):
        p.solve({"SPDC-1.p_target_mw": 1e12})
    # The prepared solver still works afterwards.
    assert p.solve().converged


def test_bad_generate():
    with pytest.raises(ValueError):
        hvdcflow.generate(1)


def test_set_points_beyond_the_loadability(data):
    # Bb-B1 draws 300 GW and SPDC-1 is fixed at n_H = 0: no power flow exists; scaled from zero,
    # the loads solve up to a fraction of the set-points, and the error says so (as `solve` does).
    text = (data / "cigre_dcs3.toml").read_text().replace("p_mw = -250.0", "p_mw = -300000", 1)
    grid = hvdcflow.parse_case(text, "absurd.toml").with_pfc("SPDC-1", n_h=0.0)
    with pytest.raises(hvdcflow.SolveError) as e:
        grid.solve()
    assert e.value.kind == "beyond_loadability"
    assert not isinstance(e.value, hvdcflow.NotConvergedError)
    assert "beyond the grid's loadability" in str(e.value) and "Bb-B1" in str(e.value)
