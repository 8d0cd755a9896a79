#!/usr/bin/env python3
"""Independent reference DC power flow for hvdcflow test fixtures (pure Python 3.11, stdlib only).

Written from the specification only (docs/interfaces §1 and §3, the paper's eqs. 1, 6, 7 and the
per-unit conventions of docs/cigre_dcs3.md), without reading the Rust solver.

Formulation (deliberately different from "merge a PFC's two buses into one node"):

  unknowns   x = [ V_i for every non-slack bus i ]
                 + [ P_d for every PFC d ]            (power through the device, input -> output)
                 + [ n_d for every PFC d in power mode ]
  equations  F = [ bus balance at every non-slack bus i:
                     P_ext_i(V_i) + sum_{d: out(d)=i} P_d - sum_{d: in(d)=i} P_d
                                  - V_i * sum_j G_ij V_j = 0 ]
                 + [ PFC constraint: V_out(d) - (1 + n_d) V_in(d) = 0 ]          (one per PFC)
                 + [ control: -p_into(line, at) - p_target = 0 ]                 (power mode only)

  DC/DC converters (ideal, lossless two-ports between buses of possibly different voltage bases)
  add, per converter d: the unknown P_d (power input -> output, same sign use as a PFC's in the bus
  balances), the kV ratio equation  ratio_d V_in(d) kV_in / kV_out - V_out(d) = 0  (per unit of the
  output bus's base), and in power mode the unknown ratio_d with the equation  P_d - P_set = 0.
  A fixed-mode converter's ratio is a constant.  Per-bus voltage bases (base_voltage_kv on a bus,
  default the grid's) enter only through a line's Z_base (a line joins buses of one base) and the
  kV ratio equation; the power base is one for the whole system.

  with p_into(line, a) = V_a (V_a - V_o) g_series + (g_shunt / 2) V_a^2, the power flowing from
  bus a into the line (o the line's other end), and P_ext_i the bus's scheduled injection:
  P-bus: P_set; droop: P_set - (V - V_set) / k.  Slack voltages are constants.  A slack bus's
  power is the result of its own balance: P_slack = V_s sum_j G_sj V_j + sum_{in=s} P_d
  - sum_{out=s} P_d.

Newton-Raphson with an analytic Jacobian (checked against a central finite difference,
h = 1e-7, with --check-jacobian), Gaussian elimination with partial pivoting, flat start
(V = 1, n = 0, P_d = 0), converged when max |F| < 1e-12.

Usage:
  independent_solver.py CASE.toml [--pfc ID=blocked|ID=n_h:X|ID=p_pu:X|ID=p_mw:X]... [--fixture]
                                  [--check-jacobian]
Prints one JSON document on stdout.  --fixture prints the tests/cases/*.expected.json layout.
"""

import json
import sys
import tomllib

CONDUCTORS = {"bipolar": 2, "symmetric_monopole": 2, "asymmetric_monopole": 1}


class CaseError(Exception):
    pass


def one_of(rec, keys, what):
    given = [k for k in keys if k in rec]
    if len(given) != 1:
        raise CaseError(f"{what}: exactly one of {keys} expected, got {given}")
    return given[0]


def power_pu(rec, stem, s_base, what, default=None):
    mw, pu = f"{stem}_mw", f"{stem}_pu"
    if mw in rec and pu in rec:
        raise CaseError(f"{what}: both {mw} and {pu}")
    if mw in rec:
        return float(rec[mw]) / s_base
    if pu in rec:
        return float(rec[pu])
    if default is None:
        raise CaseError(f"{what}: {mw} or {pu} required")
    return default


def load(path):
    with open(path, "rb") as f:
        case = tomllib.load(f)
    grid = case["grid"]
    s_base = float(grid["base_power_mw"])
    v_base = float(grid["base_voltage_kv"])
    z_base = v_base * v_base / s_base
    cond = CONDUCTORS[grid["configuration"]]

    buses = []
    for b in case.get("bus", []):
        t = b["type"]
        if not b.get("in_service", True) or float(b.get("deadband_pu", 0.0)) != 0.0:
            raise CaseError(f"bus {b['id']}: in_service = false and deadband_pu are not modelled here")
        rec = {"id": b["id"], "type": t, "kv": float(b.get("base_voltage_kv", v_base))}
        if t == "slack":
            rec["v"] = float(b["v_pu"])
        elif t == "p":
            rec["p"] = power_pu(b, "p", s_base, b["id"], default=0.0)
        elif t == "droop":
            rec["v_set"] = float(b["v_set_pu"])
            rec["p_set"] = power_pu(b, "p_set", s_base, b["id"])
            rec["k"] = float(b["droop_pu"])
        else:
            raise CaseError(f"bus {b['id']}: unknown type {t}")
        buses.append(rec)
    idx = {b["id"]: i for i, b in enumerate(buses)}
    if len(idx) != len(buses):
        raise CaseError("duplicate bus id")

    lines = []
    for ln in case.get("line", []):
        if not ln.get("in_service", True):
            raise CaseError(f"line {ln['id']}: in_service = false is not modelled here")
        kv_f, kv_t = buses[idx[ln["from"]]]["kv"], buses[idx[ln["to"]]]["kv"]
        if kv_f != kv_t:
            raise CaseError(f"line {ln['id']}: joins buses of different voltage bases")
        z_base = kv_f * kv_f / s_base
        circuits = int(ln.get("circuits", 1))
        which = one_of(ln, ["r_pu", "r_ohm", "r_ohm_per_km"], ln["id"])
        if which == "r_pu":
            # loop resistance of the whole line, per unit; hvdcflow accepts it only with circuits = 1
            if circuits != 1:
                raise SystemExit(f"line {ln['id']}: r_pu with circuits = {circuits} is ambiguous")
            r_pu = float(ln["r_pu"])
        else:
            r_ohm = float(ln["r_ohm"]) if which == "r_ohm" else float(ln["r_ohm_per_km"]) * float(ln["length_km"])
            r_pu = cond * r_ohm / circuits / z_base
        g_sh = 0.0
        if float(ln.get("g_us_per_km", 0.0)) != 0.0:
            g_sh = float(ln["g_us_per_km"]) * 1e-6 * float(ln["length_km"]) * circuits / cond * z_base
        lines.append({"id": ln["id"], "f": idx[ln["from"]], "t": idx[ln["to"]], "g": 1.0 / r_pu, "gsh": g_sh})
        # lines keep their case order; ids used for output
    lidx = {l["id"]: i for i, l in enumerate(lines)}

    pfcs = []
    for p in case.get("pfc", []):
        rec = {"id": p["id"], "in": idx[p["input"]], "out": idx[p["output"]], "mode": p["mode"]}
        if p["mode"] == "fixed":
            rec["n"] = float(p["n_h"])
        elif p["mode"] == "blocked":
            rec["n"] = 0.0
        elif p["mode"] == "power":
            rec["line"] = lidx[p["line"]]
            rec["at"] = idx[p.get("at", p["output"])]
            rec["target"] = power_pu(p, "p_target", s_base, p["id"])
        else:
            raise CaseError(f"pfc {p['id']}: unknown mode")
        pfcs.append(rec)

    dcdcs = []
    for d in case.get("dcdc", []):
        if not d.get("in_service", True):
            raise CaseError(f"dcdc {d['id']}: in_service = false is not modelled here")
        i, o = idx[d["input"]], idx[d["output"]]
        rec = {"id": d["id"], "in": i, "out": o, "mode": d["mode"],
               "kv_in": buses[i]["kv"], "kv_out": buses[o]["kv"],
               # default ratio: that of the two bases (1 pu/pu)
               "ratio": float(d.get("ratio", buses[o]["kv"] / buses[i]["kv"]))}
        if d["mode"] == "power":
            rec["p_set"] = power_pu(d, "p", s_base, d["id"])
        elif d["mode"] != "fixed":
            raise CaseError(f"dcdc {d['id']}: unknown mode")
        dcdcs.append(rec)
    return {"name": grid.get("name", ""), "s_base": s_base, "buses": buses, "lines": lines, "pfcs": pfcs,
            "dcdcs": dcdcs}


def apply_override(net, text):
    pid, _, setting = text.partition("=")
    p = next(p for p in net["pfcs"] if p["id"] == pid)
    if setting == "blocked":
        p.update(mode="blocked", n=0.0)
    elif setting.startswith("n_h:"):
        p.update(mode="fixed", n=float(setting[4:]))
    elif setting.startswith("p_pu:") or setting.startswith("p_mw:"):
        if "line" not in p:
            raise CaseError(f"{pid}: power override needs a controlled line in the case")
        val = float(setting[5:])
        p.update(mode="power", target=val if setting.startswith("p_pu:") else val / net["s_base"])
    else:
        raise CaseError(f"bad override {text}")


def g_matrix(net):
    n = len(net["buses"])
    G = [[0.0] * n for _ in range(n)]
    for l in net["lines"]:
        f, t, g, h = l["f"], l["t"], l["g"], l["gsh"]
        G[f][f] += g + h / 2
        G[t][t] += g + h / 2
        G[f][t] -= g
        G[t][f] -= g
    return G


def p_into(line, a, v):
    """Power flowing from bus a (an end of line) into the line."""
    o = line["t"] if a == line["f"] else line["f"]
    if a not in (line["f"], line["t"]):
        raise CaseError("`at` is not an end of the controlled line")
    return v[a] * (v[a] - v[o]) * line["g"] + 0.5 * line["gsh"] * v[a] * v[a]


class Problem:
    def __init__(self, net):
        self.net = net
        self.G = g_matrix(net)
        b = net["buses"]
        self.vbus = [i for i, x in enumerate(b) if x["type"] != "slack"]  # voltage unknowns
        self.npd = len(net["pfcs"])
        self.pw = [d for d, p in enumerate(net["pfcs"]) if p["mode"] == "power"]  # n unknowns
        self.ndc = len(net["dcdcs"])  # P_d unknowns of the DC/DCs
        self.dpw = [d for d, c in enumerate(net["dcdcs"]) if c["mode"] == "power"]  # ratio unknowns
        self.o_dc = len(self.vbus) + self.npd + len(self.pw)
        self.size = self.o_dc + self.ndc + len(self.dpw)

    def unpack(self, x):
        b = self.net["buses"]
        v = [x_["v"] if x_["type"] == "slack" else None for x_ in b]
        for k, i in enumerate(self.vbus):
            v[i] = x[k]
        o = len(self.vbus)
        pd = x[o:o + self.npd]
        nn = [p.get("n", 0.0) for p in self.net["pfcs"]]
        for k, d in enumerate(self.pw):
            nn[d] = x[o + self.npd + k]
        return v, pd, nn

    def unpack_dc(self, x):
        o = self.o_dc
        pc = x[o:o + self.ndc]
        rr = [c["ratio"] for c in self.net["dcdcs"]]
        for k, d in enumerate(self.dpw):
            rr[d] = x[o + self.ndc + k]
        return pc, rr

    def p_ext(self, i, vi):
        b = self.net["buses"][i]
        if b["type"] == "p":
            return b["p"]
        if b["type"] == "droop":
            return b["p_set"] - (vi - b["v_set"]) / b["k"]
        raise AssertionError

    def p_calc(self, v):
        G = self.G
        return [v[i] * sum(G[i][j] * v[j] for j in range(len(v))) for i in range(len(v))]

    def residual(self, x):
        v, pd, nn = self.unpack(x)
        pc = self.p_calc(v)
        bal = {i: self.p_ext(i, v[i]) - pc[i] for i in self.vbus}
        for d, p in enumerate(self.net["pfcs"]):
            if p["out"] in bal:
                bal[p["out"]] += pd[d]
            if p["in"] in bal:
                bal[p["in"]] -= pd[d]
        pc_dc, rr = self.unpack_dc(x)
        for d, c in enumerate(self.net["dcdcs"]):
            if c["out"] in bal:
                bal[c["out"]] += pc_dc[d]
            if c["in"] in bal:
                bal[c["in"]] -= pc_dc[d]
        F = [bal[i] for i in self.vbus]
        for d, p in enumerate(self.net["pfcs"]):
            F.append(v[p["out"]] - (1.0 + nn[d]) * v[p["in"]])
        for d in self.pw:
            p = self.net["pfcs"][d]
            F.append(-p_into(self.net["lines"][p["line"]], p["at"], v) - p["target"])
        for d, c in enumerate(self.net["dcdcs"]):
            F.append(rr[d] * v[c["in"]] * c["kv_in"] / c["kv_out"] - v[c["out"]])
        for d in self.dpw:
            F.append(pc_dc[d] - self.net["dcdcs"][d]["p_set"])
        return F

    def jacobian(self, x):
        v, pd, nn = self.unpack(x)
        G = self.G
        nb = len(v)
        col = {i: k for k, i in enumerate(self.vbus)}
        o = len(self.vbus)
        J = [[0.0] * self.size for _ in range(self.size)]
        for r, i in enumerate(self.vbus):
            s = sum(G[i][j] * v[j] for j in range(nb))
            for j in range(nb):
                if j in col:
                    J[r][col[j]] -= v[i] * G[i][j]
            J[r][col[i]] -= s
            if self.net["buses"][i]["type"] == "droop":
                J[r][col[i]] -= 1.0 / self.net["buses"][i]["k"]
            for d, p in enumerate(self.net["pfcs"]):
                if p["out"] == i:
                    J[r][o + d] += 1.0
                if p["in"] == i:
                    J[r][o + d] -= 1.0
        r = len(self.vbus)
        for d, p in enumerate(self.net["pfcs"]):
            if p["out"] in col:
                J[r][col[p["out"]]] += 1.0
            if p["in"] in col:
                J[r][col[p["in"]]] -= 1.0 + nn[d]
            if d in self.pw:
                J[r][o + self.npd + self.pw.index(d)] = -v[p["in"]]
            r += 1
        for d in self.pw:
            p = self.net["pfcs"][d]
            line = self.net["lines"][p["line"]]
            a = p["at"]
            b_ = line["t"] if a == line["f"] else line["f"]
            # -p_into = -(v_a^2 g - v_a v_b g + gsh/2 v_a^2)
            if a in col:
                J[r][col[a]] += -(2 * v[a] * line["g"] - v[b_] * line["g"] + line["gsh"] * v[a])
            if b_ in col:
                J[r][col[b_]] += v[a] * line["g"]
            r += 1
        pc_dc, rr = self.unpack_dc(x)
        od = self.o_dc
        for rb, i in enumerate(self.vbus):
            for d, c in enumerate(self.net["dcdcs"]):
                if c["out"] == i:
                    J[rb][od + d] += 1.0
                if c["in"] == i:
                    J[rb][od + d] -= 1.0
        for d, c in enumerate(self.net["dcdcs"]):
            k = c["kv_in"] / c["kv_out"]
            if c["in"] in col:
                J[r][col[c["in"]]] += rr[d] * k
            if c["out"] in col:
                J[r][col[c["out"]]] -= 1.0
            if d in self.dpw:
                J[r][od + self.ndc + self.dpw.index(d)] = v[c["in"]] * k
            r += 1
        for d in self.dpw:
            J[r][od + d] = 1.0
            r += 1
        return J

    def fd_jacobian(self, x, h=1e-7):
        J = [[0.0] * self.size for _ in range(self.size)]
        for c in range(self.size):
            xp = list(x)
            xm = list(x)
            xp[c] += h
            xm[c] -= h
            fp, fm = self.residual(xp), self.residual(xm)
            for r in range(self.size):
                J[r][c] = (fp[r] - fm[r]) / (2 * h)
        return J

    def flat_start(self):
        # DC/DC: P_d = 0 and the case's ratio (its initial guess in power mode)
        ratios = [self.net["dcdcs"][d]["ratio"] for d in self.dpw]
        return [1.0] * len(self.vbus) + [0.0] * self.npd + [0.0] * len(self.pw) + [0.0] * self.ndc + ratios


def gauss_solve(A, b):
    """Solves A x = b by Gaussian elimination with partial pivoting."""
    n = len(b)
    M = [list(A[i]) + [b[i]] for i in range(n)]
    scale = max(1.0, max(abs(a) for row in A for a in row))
    for k in range(n):
        piv = max(range(k, n), key=lambda r: abs(M[r][k]))
        if abs(M[piv][k]) < 1e-14 * scale:
            raise ArithmeticError(f"singular Jacobian at column {k}")
        M[k], M[piv] = M[piv], M[k]
        for r in range(k + 1, n):
            f = M[r][k] / M[k][k]
            if f != 0.0:
                Mr, Mk = M[r], M[k]
                for c in range(k, n + 1):
                    Mr[c] -= f * Mk[c]
    x = [0.0] * n
    for k in range(n - 1, -1, -1):
        x[k] = (M[k][n] - sum(M[k][c] * x[c] for c in range(k + 1, n))) / M[k][k]
    return x


def newton(prob, tol=1e-12, max_iter=50, check_jacobian=False):
    x = prob.flat_start()
    history = []
    for it in range(max_iter + 1):
        F = prob.residual(x)
        m = max((abs(f) for f in F), default=0.0)
        history.append(m)
        if m < tol:
            return x, it, history
        J = prob.jacobian(x)
        if check_jacobian:
            Jf = prob.fd_jacobian(x)
            dev = max(abs(J[r][c] - Jf[r][c]) for r in range(prob.size) for c in range(prob.size))
            print(f"iter {it}: max |J_analytic - J_fd| = {dev:.3e}", file=sys.stderr)
        dx = gauss_solve(J, [-f for f in F])
        x = [a + b for a, b in zip(x, dx)]
    raise ArithmeticError(f"not converged, mismatch history {history}")


def solve(net, check_jacobian=False):
    prob = Problem(net)
    x, iters, hist = newton(prob, check_jacobian=check_jacobian)
    v, pd, nn = prob.unpack(x)
    pc_dc, rr = prob.unpack_dc(x)
    pc = prob.p_calc(v)
    buses = {}
    for i, b in enumerate(net["buses"]):
        if b["type"] == "slack":
            p = pc[i]
            for d, q in enumerate(net["pfcs"]):
                if q["in"] == i:
                    p += pd[d]
                if q["out"] == i:
                    p -= pd[d]
            for d, c in enumerate(net["dcdcs"]):
                if c["in"] == i:
                    p += pc_dc[d]
                if c["out"] == i:
                    p -= pc_dc[d]
        else:
            p = prob.p_ext(i, v[i])
        buses[b["id"]] = {"v_pu": v[i], "p_pu": p, "v_kv": v[i] * b["kv"]}
    lines = {}
    losses = 0.0
    for l in net["lines"]:
        pf, pt = p_into(l, l["f"], v), p_into(l, l["t"], v)
        losses += pf + pt
        lines[l["id"]] = {"p_from_pu": pf, "p_to_pu": pt}
    pfcs = {}
    for d, q in enumerate(net["pfcs"]):
        pfcs[q["id"]] = {"n_h": nn[d], "p_in_to_out_pu": pd[d]}
    dcdcs = {}
    for d, c in enumerate(net["dcdcs"]):
        dcdcs[c["id"]] = {"ratio": rr[d], "p_in_to_out_pu": pc_dc[d],
                          "v_in_kv": v[c["in"]] * c["kv_in"], "v_out_kv": v[c["out"]] * c["kv_out"]}
    islands = island_summary(net, v, buses, lines, pc_dc)
    return {
        "case": net["name"],
        "iterations": iters,
        "max_mismatch_pu": hist[-1],
        "mismatch_history_pu": hist,
        "buses": buses,
        "lines": lines,
        "pfcs": pfcs,
        "dcdcs": dcdcs,
        "islands": islands,
        "losses_pu": losses,
        "total_injection_pu": sum(b["p_pu"] for b in buses.values()),
    }


def island_summary(net, v, buses, lines, pc_dc):
    """Islands = buses joined by lines and PFCs (DC/DCs join islands), numbered from 1 in order of
    their first bus; per island: buses, losses, slack power and DC/DC power brought in (pu)."""
    n = len(net["buses"])
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for e in net["lines"] + net["pfcs"]:
        a, b = (e["f"], e["t"]) if "f" in e else (e["in"], e["out"])
        parent[find(a)] = find(b)
    number = {}
    for i in range(n):
        number.setdefault(find(i), len(number) + 1)
    out = {}
    for i, b in enumerate(net["buses"]):
        k = number[find(i)]
        isl = out.setdefault(k, {"buses": 0, "base_voltage_kv": b["kv"], "losses_pu": 0.0,
                                 "slack_p_pu": 0.0, "dcdc_in_pu": 0.0})
        isl["buses"] += 1
        if b["type"] == "slack":
            isl["slack_p_pu"] += buses[b["id"]]["p_pu"]
    for l in net["lines"]:
        out[number[find(l["f"])]]["losses_pu"] += lines[l["id"]]["p_from_pu"] + lines[l["id"]]["p_to_pu"]
    for d, c in enumerate(net["dcdcs"]):
        out[number[find(c["out"])]]["dcdc_in_pu"] += pc_dc[d]
        out[number[find(c["in"])]]["dcdc_in_pu"] -= pc_dc[d]
    return {str(k): out[k] for k in sorted(out)}


SOURCE = (
    "tests/reference/independent_solver.py (independent formulation: unknowns V of every non-slack "
    "bus, device power P_d of every PFC and n_H of every power-mode PFC; equations: power balance at "
    "every non-slack bus with the device power as an extra term, V_out - (1+n_H) V_in = 0 per PFC, "
    "line-power control equation per power-mode PFC; DC/DC converters: device power P_d input -> "
    "output, kV ratio equation, ratio unknown and P_d = P_set in power mode; per-bus voltage bases; Newton-Raphson with analytic Jacobian, flat "
    "start, max mismatch < 1e-12)"
)


def main(argv):
    args = argv[1:]
    path, overrides, fixture, check = None, [], False, False
    while args:
        a = args.pop(0)
        if a == "--pfc":
            overrides.append(args.pop(0))
        elif a == "--fixture":
            fixture = True
        elif a == "--check-jacobian":
            check = True
        else:
            path = a
    net = load(path)
    for o in overrides:
        apply_override(net, o)
    res = solved = solve(net, check_jacobian=check)
    if fixture:
        res = {
            "source": SOURCE,
            "max_mismatch_pu": res["max_mismatch_pu"],
            "buses": res["buses"],
            "lines": res["lines"],
            "pfcs": res["pfcs"],
            "losses_pu": res["losses_pu"],
        }
        if net["dcdcs"]:
            res["dcdcs"] = solved["dcdcs"]
            res["islands"] = solved["islands"]
    json.dump(res, sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main(sys.argv)
