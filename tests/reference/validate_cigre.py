#!/usr/bin/env python3
"""Checks independent_solver.py against the independent reference values printed in
docs/cigre_dcs3.md (7 decimals for voltages, slack power and n_H; 6 for line powers and
losses).  Agreement must be within 1e-7 (printed rounding is at most 5e-8) for 7-decimal figures,
and within 1e-6 for the 6-decimal ones.  Run from the crate root."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import independent_solver as s  # noqa: E402

ORDER = ["Bb-B1", "Bb-B2", "Bb-B4", "Bb-B4s", "Bb-C2", "Bb-D1", "Bb-E1"]
CASES = [
    ("base", "data/cigre_dcs3.toml", ["SPDC-1=blocked"],
     [1.0010572, 0.9986657, 0.9997359, 0.9997359, 1.0047902, 1.0079869, 1.0045220, -1.8806482, 0.0],
     {"losses": 0.019352, "B1-B4s from": 0.371274, "B1-B4s received": 0.370784}),
    ("0.5 pu", "data/cigre_dcs3.toml", ["SPDC-1=p_pu:0.5"],
     [1.0006926, 0.9998171, 1.0008860, 0.9989094, 1.0047099, 1.0077857, 1.0042391, -1.8803869, -0.0019749],
     {"losses": 0.019613}),
    ("0.4 pu", "data/cigre_dcs3.toml", ["SPDC-1=p_pu:0.4"],
     [1.0009748, 0.9989263, 0.9999962, 0.9995492, 1.0047721, 1.0079414, 1.0044581, -1.8806338, -0.0004470],
     {}),
    ("base, shunt", "data/cigre_dcs3_shunt.toml", ["SPDC-1=blocked"],
     [1.0010254, 0.9986430, 0.9997132, 0.9997132, 1.0047513, 1.0079238, 1.0044654, -1.8530000, 0.0],
     {"losses": 0.047000}),
    ("0.5 pu, shunt", "data/cigre_dcs3_shunt.toml", ["SPDC-1=p_pu:0.5"],
     [1.0006537, 0.9998171, 1.0008860, 0.9988704, 1.0046694, 1.0077186, 1.0041770, -1.8527387, -0.0020138],
     {"losses": 0.047261}),
]

worst7 = worst6 = 0.0
ok = True
for name, path, ov, ref, extra in CASES:
    net = s.load(path)
    for o in ov:
        s.apply_override(net, o)
    r = s.solve(net)
    got = [r["buses"][b]["v_pu"] for b in ORDER] + [r["buses"]["Bb-A1"]["p_pu"], r["pfcs"]["SPDC-1"]["n_h"]]
    dev = max(abs(a - b) for a, b in zip(got, ref))
    worst7 = max(worst7, dev)
    ok &= dev <= 1e-7
    line = r["lines"]["B1-B4s"]
    vals = {"losses": r["losses_pu"], "B1-B4s from": line["p_from_pu"], "B1-B4s received": -line["p_to_pu"]}
    d6 = max((abs(vals[k] - v) for k, v in extra.items()), default=0.0)
    worst6 = max(worst6, d6)
    ok &= d6 <= 1e-6
    print(f"{name:14s} max |dev| (7-decimal figures) = {dev:.2e}; (6-decimal figures) = {d6:.2e};"
          f" mismatch {r['max_mismatch_pu']:.1e}; sum P - losses = {r['total_injection_pu'] - r['losses_pu']:.1e}")
print(f"largest deviation: {worst7:.2e} (7-decimal), {worst6:.2e} (6-decimal) -> {'OK' if ok else 'FAIL'}")
sys.exit(0 if ok else 1)
