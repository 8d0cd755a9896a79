"""The hvdcflow binary, for the tests that compare with the command line: $HVDCFLOW_BIN, else the
workspace's target/release or target/debug build (`cargo test` builds the latter)."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def binary():
    env = os.environ.get("HVDCFLOW_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "hvdcflow"
        if p.exists():
            return str(p)
    pytest.skip("no hvdcflow binary: run `cargo build` (or set HVDCFLOW_BIN)")


def run(*args):
    out = subprocess.run([binary(), *map(str, args)], capture_output=True, text=True, cwd=ROOT)
    return out
