"""from_pandapower: hvdcflow's result equals pandapower's own runpp on the same net (<= 1e-8 pu),
for nets built with pandapower's create functions."""

import warnings

import numpy as np
import pytest

import hvdcflow

pp = pytest.importorskip("pandapower")

TOL_PU = 1e-8


def ac_part(net, n):
    """An external grid and `n` AC buses behind lines, where the VSCs connect (pandapower's VSC
    must not sit at the external grid's bus)."""
    b0 = pp.create_bus(net, 380)
    pp.create_ext_grid(net, b0)
    buses = []
    for _ in range(n):
        b = pp.create_bus(net, 380)
        pp.create_line_from_parameters(net, b0, b, 10, 0.01, 0.1, 0, 2)
        buses.append(b)
    return buses


def vsc(net, ac, dc, mode, value):
    pp.create_vsc(net, ac, dc, r_ohm=0.1, x_ohm=1.0, r_dc_ohm=0.1, control_mode_ac="q_mvar",
                  control_value_ac=0.0, control_mode_dc=mode, control_value_dc=value)


def meshed():
    """Four DC buses in a mesh, a vm_pu VSC as the reference, a p_mw VSC and a DC load."""
    net = pp.create_empty_network(sn_mva=100)
    ac = ac_part(net, 2)
    d = [pp.create_bus_dc(net, 320) for _ in range(4)]
    pp.create_line_dc_from_parameters(net, d[0], d[1], 100, 0.0114, 2.0)
    pp.create_line_dc_from_parameters(net, d[1], d[2], 200, 0.0114, 2.0)
    pp.create_line_dc_from_parameters(net, d[0], d[2], 150, 0.0114, 2.0)
    pp.create_line_dc_from_parameters(net, d[2], d[3], 50, 0.0114, 2.0)
    vsc(net, ac[0], d[0], "vm_pu", 1.0)
    vsc(net, ac[1], d[3], "p_mw", 100.0)
    pp.create_load_dc(net, d[1], p_dc_mw=200.0)
    return net


def source_and_parallel():
    """A DC source as the reference, parallel circuits, a scaled load, a rectifying VSC."""
    net = pp.create_empty_network(sn_mva=250)
    ac = ac_part(net, 1)
    d = [pp.create_bus_dc(net, 525) for _ in range(5)]
    pp.create_line_dc_from_parameters(net, d[0], d[1], 300, 0.0095, 1.8, parallel=2)
    pp.create_line_dc_from_parameters(net, d[1], d[2], 120, 0.0133, 1.5)
    pp.create_line_dc_from_parameters(net, d[2], d[3], 80, 0.0133, 1.5, df=0.8)
    pp.create_line_dc_from_parameters(net, d[3], d[4], 200, 0.0095, 1.8)
    pp.create_line_dc_from_parameters(net, d[4], d[1], 250, 0.0095, 1.8)
    pp.create_source_dc(net, d[0], vm_pu=1.02)
    vsc(net, ac[0], d[2], "p_mw", -400.0)  # -400 MW taken out: 400 MW into the DC grid
    pp.create_load_dc(net, d[3], p_dc_mw=300.0, scaling=1.5)
    pp.create_load_dc(net, d[4], p_dc_mw=250.0)
    return net


def two_grids_and_an_outage():
    """Two DC grids of different voltages, each with its own vm_pu VSC, and a line out."""
    net = pp.create_empty_network(sn_mva=100)
    ac = ac_part(net, 4)
    a = [pp.create_bus_dc(net, 320) for _ in range(3)]
    b = [pp.create_bus_dc(net, 400) for _ in range(3)]
    pp.create_line_dc_from_parameters(net, a[0], a[1], 100, 0.0114, 2.0)
    pp.create_line_dc_from_parameters(net, a[1], a[2], 100, 0.0114, 2.0)
    pp.create_line_dc_from_parameters(net, a[0], a[2], 100, 0.0114, 2.0, in_service=False)
    pp.create_line_dc_from_parameters(net, b[0], b[1], 150, 0.0095, 2.0)
    pp.create_line_dc_from_parameters(net, b[1], b[2], 150, 0.0095, 2.0)
    pp.create_line_dc_from_parameters(net, b[0], b[2], 150, 0.0095, 2.0)
    vsc(net, ac[0], a[0], "vm_pu", 0.99)
    vsc(net, ac[1], a[2], "p_mw", 150.0)
    vsc(net, ac[2], b[0], "vm_pu", 1.01)
    vsc(net, ac[3], b[1], "p_mw", -300.0)
    pp.create_load_dc(net, b[2], p_dc_mw=120.0)
    return net


NETS = {"meshed": meshed, "source_and_parallel": source_and_parallel,
        "two_grids_and_an_outage": two_grids_and_an_outage}


def runpp(net):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # 1e-10 MVA: 1e-12 pu on these bases, far below the parity tolerance (runpp needs more
        # than its default iterations on some of these nets to get there).
        pp.runpp(net, tolerance_mva=1e-10, max_iteration=50)


@pytest.mark.parametrize("name", list(NETS))
def test_parity_with_runpp(name):
    net = NETS[name]()
    runpp(net)
    pf = hvdcflow.from_pandapower(net).solve(tolerance_pu=1e-12)
    ids = [str(i) for i in net.bus_dc.index]
    dv = np.abs(pf.buses.loc[ids, "v_pu"].to_numpy() - net.res_bus_dc.vm_pu.to_numpy())
    assert dv.max() <= TOL_PU, f"largest voltage difference {dv.max():.2e} pu"
    on = net.line_dc.index[net.line_dc.in_service]
    lines = pf.lines.loc[[str(i) for i in on]]
    res = net.res_line_dc.loc[on]
    s_base = net.sn_mva
    assert np.abs(lines.p_from_mw.to_numpy() - res.p_from_mw.to_numpy()).max() / s_base <= TOL_PU
    assert np.abs(lines.p_to_mw.to_numpy() - res.p_to_mw.to_numpy()).max() / s_base <= TOL_PU
    assert np.abs(lines.loss_mw.to_numpy() - res.pl_mw.to_numpy()).max() / s_base <= TOL_PU
    # hvdcflow's i_ka is per circuit, pandapower's the line's (all `parallel` circuits).
    parallel = net.line_dc.loc[on, "parallel"].to_numpy()
    assert np.abs(np.abs(lines.i_ka.to_numpy()) * parallel - res.i_ka.to_numpy()).max() <= 1e-8
    assert np.abs(lines.loading_percent.to_numpy() - res.loading_percent.to_numpy()).max() <= 1e-6
    off = net.line_dc.index[~net.line_dc.in_service]
    for i in off:
        assert not pf.lines.loc[str(i), "in_service"]


def test_ids_bases_and_slack_power():
    net = meshed()
    runpp(net)
    g = hvdcflow.from_pandapower(net, name="mesh")
    assert g.name == "mesh" and g.base_power_mw == 100.0 and g.base_voltage_kv == 320.0
    assert g.configuration == "asymmetric_monopole"
    assert g.bus_ids == ["0", "1", "2", "3"]
    pf = g.solve()
    # pandapower reports the slack VSC's DC power as drawn from the grid (load sign).
    assert abs(pf.buses.loc["0", "p_mw"] + net.res_bus_dc.p_mw[0]) <= 1e-6


def test_runpp_ignores_line_shunt_conductance_so_it_is_dropped():
    results = []
    for g_us in (0.0, 5.0):
        net = meshed()
        net.line_dc.loc[1, "g_us_per_km"] = g_us
        runpp(net)
        results.append(net.res_bus_dc.vm_pu.to_numpy().copy())
    assert np.array_equal(results[0], results[1])  # pandapower: no effect
    with pytest.warns(UserWarning, match="g_us_per_km"):
        g = hvdcflow.from_pandapower(net)
    assert np.abs(g.solve().buses.v_pu.to_numpy() - results[1]).max() <= TOL_PU


def test_what_is_not_mapped_is_refused():
    net = meshed()
    net.vsc.loc[1, "pl_dc_mw"] = 1.0
    with pytest.raises(ValueError, match="pl_dc_mw"):
        hvdcflow.from_pandapower(net)
    net = meshed()
    pp.create_source_dc(net, 0, vm_pu=1.0)  # a second reference at bus 0
    with pytest.raises(ValueError, match="already has a voltage reference"):
        hvdcflow.from_pandapower(net)
    empty = pp.create_empty_network()
    with pytest.raises(ValueError, match="no DC buses"):
        hvdcflow.from_pandapower(empty)


def test_an_island_without_reference_is_a_case_error():
    net = meshed()
    net.vsc.loc[0, "control_mode_dc"] = "p_mw"
    with pytest.raises(hvdcflow.CaseError, match="no slack"):
        hvdcflow.from_pandapower(net)


def test_a_bus_out_of_service():
    net = meshed()
    net.bus_dc.loc[3, "in_service"] = False  # its VSC and line leave the solve with it
    runpp(net)
    pf = hvdcflow.from_pandapower(net).solve()
    on = ["0", "1", "2"]
    dv = np.abs(pf.buses.loc[on, "v_pu"].to_numpy() - net.res_bus_dc.vm_pu[:3].to_numpy())
    assert dv.max() <= TOL_PU
    assert not pf.buses.loc["3", "in_service"] and np.isnan(net.res_bus_dc.vm_pu[3])
    assert abs(pf.buses.loc["0", "p_mw"] + net.res_bus_dc.p_mw[0]) <= 1e-6
