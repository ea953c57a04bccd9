#!/usr/bin/env bash
# The package as a user gets it: a wheel built from the project (not editable), installed into a
# fresh venv, runs a bundled scenario by name from an empty folder and writes under that folder.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3.11}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$PYTHON" -m pip wheel --quiet --no-deps --wheel-dir "$work/wheel" . 2>/dev/null
"$PYTHON" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet "$work"/wheel/sixwheel-*.whl
mkdir "$work/empty"
cd "$work/empty"
XDG_CACHE_HOME="$work/cache" "$work/venv/bin/python" -m cosim run flat --out results/runs/flat
test -s results/runs/flat/summary.json
test -s results/runs/flat/trajectory.csv
test -s results/runs/flat/filmstrip.png
test -f "$work/cache/sixwheel/fmu/Plant.fmu"
echo "installed wheel: python -m cosim run flat from an empty folder: ok"
