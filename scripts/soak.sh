#!/usr/bin/env bash
# The soak with faults (issue 16): the virtual rig, a drive-mode TendonJoint.fmu under fmpy and a
# twin at 1 kHz through a zenoh router, with the rig restarted every 60 s, the router killed and
# restarted, bursts of malformed and replayed payloads, and the twin stopped and started again.
#
#   scripts/soak.sh --minutes 10            the full soak (README, "Soak with faults")
#   scripts/soak.sh --seconds 60 --rig-period 15   the CI version (tests/python/test_soak.py)
#
# Builds what it runs (the tendon-joint binary and the FMUs, incrementally), makes the venv, runs
# tests/python/soak.py, prints its JSON report (also in out/soak/report.json) and exits non-zero
# when a check fails.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
case "$CARGO_TARGET_DIR" in /*) ;; *) CARGO_TARGET_DIR="$PWD/$CARGO_TARGET_DIR" ;; esac
args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --minutes) args+=(--seconds "$(( $2 * 60 ))"); shift 2 ;;
        *) args+=("$1"); shift ;;
    esac
done
bash scripts/setup.sh
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
cargo build --quiet --release -p tendon_joint_cli --bin tendon-joint
cargo xtask dist >/dev/null
exec .venv/bin/python tests/python/soak.py "${args[@]}"
