"""Tables II and III of the founding paper through Python, against the reference values the Rust
tests use (tests/paper/table2.rs, table3.rs: REF, 7 decimals, tolerance 6e-8)."""

import pytest

import hvdcflow

IDS = ["Bb-A1", "Bb-B1", "Bb-B2", "Bb-B4", "Bb-B4s", "Bb-C2", "Bb-D1", "Bb-E1"]
REF_TOL = 6e-8

# Table II (SPDC-1 blocked, n_H = 0).
TABLE2_V = [1.0, 1.0010572, 0.9986657, 0.9997359, 0.9997359, 1.0047902, 1.0079869, 1.0045220]
# Table III (0.5 pu received at Bb-B4s).
TABLE3_V = [1.0, 1.0006926, 0.9998171, 1.0008860, 0.9989094, 1.0047099, 1.0077857, 1.0042391]
TABLE3_SLACK_PU = -1.8803869
TABLE3_NH = -0.0019749
# Section V re-dispatch (0.4 pu).
REDISPATCH_V = [1.0, 1.0009748, 0.9989263, 0.9999962, 0.9995492, 1.0047721, 1.0079414, 1.0044581]
REDISPATCH_SLACK_PU = -1.8806338
REDISPATCH_NH = -0.0004470


def check_voltages(pf, ref):
    v = pf.buses.loc[IDS, "v_pu"].to_numpy()
    worst = max(abs(a - b) for a, b in zip(v, ref))
    assert worst < REF_TOL, f"largest voltage difference {worst:.2e} pu"


def test_table2_blocked(dcs3):
    pf = dcs3.with_pfc("SPDC-1", blocked=True).solve()
    check_voltages(pf, TABLE2_V)
    assert pf.pfcs.loc["SPDC-1", "n_h"] == 0.0
    assert pf.pfcs.loc["SPDC-1", "mode"] == "blocked"


def test_table3_controlling(dcs3):
    pf = dcs3.solve()
    assert pf.converged
    check_voltages(pf, TABLE3_V)
    assert abs(pf.buses.loc["Bb-A1", "p_pu"] - TABLE3_SLACK_PU) < REF_TOL
    assert abs(pf.pfcs.loc["SPDC-1", "n_h"] - TABLE3_NH) < 5e-8
    # 0.5 pu received at Bb-B4s: the power from Bb-B4s into B1-B4s is -0.5 pu.
    assert abs(pf.lines.loc["B1-B4s", "p_to_pu"] + 0.5) < 1e-9
    assert pf.pfcs.loc["SPDC-1", "target_met"] is True or bool(pf.pfcs.loc["SPDC-1", "target_met"])


@pytest.mark.parametrize("how", ["p_pu", "p_mw", "prepared"])
def test_section5_redispatch(dcs3, how):
    if how == "p_pu":
        pf = dcs3.with_pfc("SPDC-1", p_pu=0.4).solve()
    elif how == "p_mw":
        pf = dcs3.with_pfc("SPDC-1", p_mw=200.0).solve()
    else:
        pf = dcs3.prepare().solve({"SPDC-1.p_target_pu": 0.4})
    check_voltages(pf, REDISPATCH_V)
    assert abs(pf.buses.loc["Bb-A1", "p_pu"] - REDISPATCH_SLACK_PU) < REF_TOL
    assert abs(pf.pfcs.loc["SPDC-1", "n_h"] - REDISPATCH_NH) < 5e-8


def test_the_readme_line_prints_n_h(dcs3, capsys):
    print(dcs3.solve().pfcs)
    out = capsys.readouterr().out
    assert "SPDC-1" in out and "-0.0019749" in out


def test_shunt_variant_solves(data):
    pf = hvdcflow.load_case(data / "cigre_dcs3_shunt.toml").solve()
    assert pf.shunt_losses_mw > 0
    assert abs(pf.lines.loc["B1-B4s", "p_to_pu"] + 0.5) < 1e-9
