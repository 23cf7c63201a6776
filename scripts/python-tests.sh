#!/usr/bin/env bash
# The Python acceptance tests of the FMUs:
#   1. a venv in .venv (created if missing) with the pinned packages of tests/python/requirements.txt
#      (fmpy 0.3.32, numpy, pytest) and requirements-bindings.txt (dask, nbclient, matplotlib);
#   2. `cargo xtask dist`, which rebuilds dist/2.0/TendonJoint.fmu and dist/3.0/TendonJoint.fmu when
#      the sources changed (a no-op build otherwise);
#   3. the package tendon_joint from ./python (pip, maturin) and the tendon-joint binary, which
#      tests/python/test_bindings.py compares with;
#   4. pytest tests/python (extra arguments are passed on, e.g. -k rollback): the FMU tests, the
#      package's tests, its Dask sweep on a loopback LocalCluster, and the tour notebook
#      (examples/python/tour.ipynb, executed by nbclient); then the 60 s soak on its own.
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
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt \
    -r tests/python/requirements-bindings.txt

cargo xtask dist

# The package tendon_joint (python/): pip builds it with maturin (from PyPI, through pip's build
# isolation) in $CARGO_TARGET_DIR, so the library is not compiled again; test.sh's clippy wrapper,
# when set, lints the bindings in the same build. The CLI is what test_bindings.py compares with.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
.venv/bin/python -m pip install --quiet --disable-pip-version-check ./python
cargo build --release --quiet -p tendon_joint_cli --bin tendon-joint

# The soak runs last, in a pytest process of its own, so that what it measures (among others, the
# measurements a busy machine drops) is not shared with the other tests' leftovers. With -k and
# the like, a run that selects nothing (exit 5) is fine.
status=0
.venv/bin/python -m pytest tests/python --ignore=tests/python/test_soak.py "$@" || status=$?
[ "$status" -eq 5 ] && status=0
soak=0
.venv/bin/python -m pytest tests/python/test_soak.py "$@" || soak=$?
[ "$soak" -eq 5 ] && soak=0
[ "$status" -ne 0 ] && exit "$status"
exit "$soak"
