"""The DC part of a pandapower 3 net as an hvdcflow grid: ``hvdcflow.from_pandapower(net)``.

pandapower's DC model (3.x, ``runpp`` on a net with ``bus_dc``, ``line_dc`` and ``vsc``) is
MATACDC's with one conductor in the loop: on the bases ``S_base = net.sn_mva`` and
``V_base = bus_dc.vn_kv``, a line carries ``P_ij = V_i (V_i - V_j) / r_pu`` with
``r_pu = r_ohm_per_km * length_km / parallel / Z_base`` and ``Z_base = V_base**2 / S_base``, and
``I = P / V``. That is hvdcflow's ``configuration = "asymmetric_monopole"`` (one conductor in the
loop) with the same bases, so the mapping is one to one:

=========================================  =====================================================
pandapower                                 hvdcflow
=========================================  =====================================================
``net.sn_mva``                             ``base_power_mw``
``bus_dc`` (id = its index)                bus; ``vn_kv`` its ``base_voltage_kv`` (the grid's is
                                           the first bus's), ``min_vm_pu`` / ``max_vm_pu`` its
                                           voltage band, ``in_service``
``line_dc`` (id = its index)               line: ``r_ohm_per_km``, ``length_km``, ``parallel``
                                           as ``circuits``, ``max_i_ka * df`` as
                                           ``rated_current_ka``, ``in_service``
``source_dc``                              slack bus at ``vm_pu``
``vsc`` with ``control_mode_dc = "vm_pu"``  slack bus at ``control_value_dc``
``vsc`` with ``control_mode_dc = "p_mw"``   ``-control_value_dc`` MW into the grid (pandapower's
                                           value is the power the VSC takes out of the DC grid)
``load_dc``                                ``-p_dc_mw * scaling`` MW into the grid
=========================================  =====================================================

Bus and line ids are the pandapower indices as text (``"0"``, ``"1"``, ...), so
``pf.buses.loc[str(i)]`` is ``net.res_bus_dc.loc[i]``.

**Dropped:** ``line_dc.g_us_per_km``. pandapower 3.5's ``runpp`` does not use it (its DC results
are the same for any value; a test checks this), so it is dropped, with a ``UserWarning`` when
non-zero, to give pandapower's answer; hvdcflow's own shunt model (``g_us_per_km`` in the case file)
would add ``V**2 * G`` of losses.

**Not mapped** (a net that needs them raises ``ValueError`` rather than giving a different
answer): a VSC's no-load losses ``pl_dc_mw`` other than 0 (a voltage-dependent shunt);
``vsc_stacked`` and ``vsc_bipolar``; the two-terminal ``dcline`` element (an AC-side model); two
voltage references (``source_dc`` / vm_pu VSCs) at one bus. **Left out** because they do not change
the DC solution: the whole AC part (a VSC in DC ``vm_pu`` or ``p_mw`` control decouples it), the
VSC's AC control, ``r_ohm``, ``x_ohm`` and ``r_dc_ohm`` (the latter lies between the DC bus, where
pandapower applies the DC control, and the converter), ``controllable``, geodata and zones.
Elements out of service are skipped (buses and lines are kept with ``in_service = false``).
pandapower has no series DC power flow controller: add PFCs to the TOML (``grid.to_toml()``) or
build the grid with them.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Dict, List, Optional

from ._native import parse_case


def _str(s: str) -> str:
    """A TOML basic string."""
    out = ['"']
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append("\\u%04x" % ord(ch))
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _num(x: float) -> str:
    """A TOML float that reads back to the same value."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{x} is not a finite number")
    return repr(x)


def _table(net: Any, name: str):
    df = getattr(net, name, None) if hasattr(net, name) else None
    if df is None:
        try:
            df = net[name]
        except (KeyError, TypeError):
            return None
    return df


def _nonempty(net: Any, name: str) -> bool:
    df = _table(net, name)
    return df is not None and len(df) > 0


def _on(row) -> bool:
    v = row.get("in_service", True)
    return bool(v) if v is not None and not (isinstance(v, float) and math.isnan(v)) else True


def to_toml(net: Any, name: Optional[str] = None) -> str:
    """The DC part of `net` as hvdcflow TOML case text (see the module documentation)."""
    for unsupported in ("vsc_stacked", "vsc_bipolar", "dcline"):
        if _nonempty(net, unsupported):
            df = _table(net, unsupported)
            if "in_service" not in df or df["in_service"].astype(bool).any():
                raise ValueError(f"net.{unsupported} is not mapped by hvdcflow.from_pandapower")
    buses = _table(net, "bus_dc")
    if buses is None or len(buses) == 0:
        raise ValueError("the net has no DC buses (net.bus_dc is empty)")
    s_base = float(net.sn_mva)
    v_base = float(buses["vn_kv"].iloc[0])

    slack: Dict[Any, float] = {}
    inject: Dict[Any, float] = {b: 0.0 for b in buses.index}

    def set_slack(bus, v, what):
        if bus not in inject:
            raise ValueError(f"{what}: unknown DC bus {bus}")
        if bus in slack:
            raise ValueError(f"{what}: DC bus {bus} already has a voltage reference")
        slack[bus] = float(v)

    src = _table(net, "source_dc")
    if src is not None:
        for i, row in src.iterrows():
            if _on(row):
                set_slack(row["bus_dc"], row["vm_pu"], f"source_dc {i}")
    vsc = _table(net, "vsc")
    if vsc is not None:
        for i, row in vsc.iterrows():
            if not _on(row):
                continue
            pl = float(row.get("pl_dc_mw", 0.0) or 0.0)
            if pl != 0.0:
                raise ValueError(f"vsc {i}: pl_dc_mw = {pl} (no-load losses) is not mapped")
            mode = row["control_mode_dc"]
            if mode == "vm_pu":
                set_slack(row["bus_dc"], row["control_value_dc"], f"vsc {i}")
            elif mode == "p_mw":
                if row["bus_dc"] not in inject:
                    raise ValueError(f"vsc {i}: unknown DC bus {row['bus_dc']}")
                inject[row["bus_dc"]] -= float(row["control_value_dc"])
            else:
                raise ValueError(f"vsc {i}: control_mode_dc = {mode!r} is not mapped")
    load = _table(net, "load_dc")
    if load is not None:
        for i, row in load.iterrows():
            if not _on(row):
                continue
            if row["bus_dc"] not in inject:
                raise ValueError(f"load_dc {i}: unknown DC bus {row['bus_dc']}")
            scaling = row.get("scaling", 1.0)
            scaling = 1.0 if scaling is None or (isinstance(scaling, float) and math.isnan(scaling)) else scaling
            inject[row["bus_dc"]] -= float(row["p_dc_mw"]) * float(scaling)

    case_name = name if name is not None else str(getattr(net, "name", "") or "pandapower net")
    out: List[str] = [
        "[grid]",
        f"name = {_str(case_name)}",
        f"base_power_mw = {_num(s_base)}",
        f"base_voltage_kv = {_num(v_base)}",
        'configuration = "asymmetric_monopole"',
        "",
    ]
    for b, row in buses.iterrows():
        out.append("[[bus]]")
        out.append(f"id = {_str(str(b))}")
        if b in slack:
            out.append('type = "slack"')
            out.append(f"v_pu = {_num(slack[b])}")
        else:
            out.append('type = "p"')
            out.append(f"p_mw = {_num(inject[b])}")
        vn = float(row["vn_kv"])
        if vn != v_base:
            out.append(f"base_voltage_kv = {_num(vn)}")
        for key, col in (("v_min_pu", "min_vm_pu"), ("v_max_pu", "max_vm_pu")):
            v = row.get(col, float("nan"))
            if v is not None and not (isinstance(v, float) and math.isnan(v)):
                out.append(f"{key} = {_num(v)}")
        if not _on(row):
            out.append("in_service = false")
        out.append("")
    lines = _table(net, "line_dc")
    if lines is not None:
        for i, row in lines.iterrows():
            out.append("[[line]]")
            out.append(f"id = {_str(str(i))}")
            out.append(f"from = {_str(str(row['from_bus_dc']))}")
            out.append(f"to = {_str(str(row['to_bus_dc']))}")
            out.append(f"r_ohm_per_km = {_num(row['r_ohm_per_km'])}")
            out.append(f"length_km = {_num(row['length_km'])}")
            parallel = int(row.get("parallel", 1) or 1)
            if parallel != 1:
                out.append(f"circuits = {parallel}")
            max_i = row.get("max_i_ka", float("nan"))
            df = row.get("df", 1.0)
            df = 1.0 if df is None or (isinstance(df, float) and math.isnan(df)) else float(df)
            if max_i is not None and not (isinstance(max_i, float) and math.isnan(max_i)) and max_i > 0:
                out.append(f"rated_current_ka = {_num(float(max_i) * df)}")
            g = float(row.get("g_us_per_km", 0.0) or 0.0)
            if g != 0.0:
                warnings.warn(
                    f"line_dc {i}: g_us_per_km = {g} dropped (pandapower's runpp does not use it)",
                    UserWarning,
                    stacklevel=3,
                )
            if not _on(row):
                out.append("in_service = false")
            out.append("")
    return "\n".join(out)


def from_pandapower(net: Any, *, name: Optional[str] = None):
    """The DC part of a pandapower 3 net (bus_dc, line_dc, source_dc, load_dc, VSCs in DC
    control) as a validated hvdcflow Grid; bus and line ids are the pandapower indices as text.
    Raises ValueError for what is not mapped (see the module hvdcflow.pandapower) and CaseError
    when the mapped case is invalid."""
    return parse_case(to_toml(net, name), "<pandapower net>")
