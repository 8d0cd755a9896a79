#!/usr/bin/env bash
# Builds and installs the Python package into a virtual environment under target/ and runs its
# pytest suite. Needs only the Rust toolchain and CPython >= 3.9 with venv; everything else
# (maturin, pytest, pandas, pandapower, dask[distributed]) comes from the package registry.
#
#   bindings/python/ci.sh            # from the repository root (or anywhere)
#   PYTHON=python3.12 bindings/python/ci.sh
#
# The venv is kept between runs (target/py-ci-venv); the tests that compare with the command line
# use target/release/hvdcflow or target/debug/hvdcflow (`cargo test` builds the latter) or
# $HVDCFLOW_BIN, and build the debug binary here when none exists.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"
python="${PYTHON:-python3}"
venv="$root/target/py-ci-venv"
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -r "$here/requirements-test.txt"
# The README's install command, into the venv (a release build of the extension module).
"$venv/bin/python" -m pip install --quiet --force-reinstall --no-deps "$here"
if [ -z "${HVDCFLOW_BIN:-}" ] && [ ! -x target/release/hvdcflow ] && [ ! -x target/debug/hvdcflow ]; then
    cargo build --bin hvdcflow
fi
# Run from outside the source tree so that the installed package is the one imported.
cd "$here/tests"
"$venv/bin/python" -m pytest -q -p no:cacheprovider "$@" .
