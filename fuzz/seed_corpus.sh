#!/usr/bin/env bash
# Seeds the fuzz corpus with every shipped case: data/*.toml and tests/cases/**/*.toml.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=fuzz/corpus/parse_and_solve
mkdir -p "$dir"
for f in data/*.toml tests/cases/*.toml tests/cases/invalid/*.toml; do
    cp "$f" "$dir/$(echo "$f" | tr / _)"
done
ls "$dir" | wc -l
