#!/usr/bin/env bash
# The Python acceptance tests of the FMUs:
#   1. a venv in .venv (created if missing) with the pinned packages of tests/python/requirements.txt
#      (fmpy 0.3.32, numpy, pytest);
#   2. `cargo xtask dist`, which rebuilds dist/2.0/TendonJoint.fmu and dist/3.0/TendonJoint.fmu when
#      the sources changed (a no-op build otherwise);
#   3. pytest tests/python (extra arguments are passed on, e.g. -k rollback).
# Exits non-zero when any step or test fails.
set -euo pipefail
cd "$(dirname "$0")/.."

# fmi-sys (the FMI header bindings) runs bindgen at build time, which needs libclang;
# scripts/setup.sh installs what a fresh machine lacks.
bash scripts/setup.sh

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt

cargo xtask dist

exec .venv/bin/python -m pytest tests/python "$@"
