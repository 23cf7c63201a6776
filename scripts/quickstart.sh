#!/usr/bin/env bash
# Quick start: builds the FMUs (dist/2.0 and dist/3.0) and runs the main job on its built-in
# defaults: the paper's open-loop sine on the prototype joint, written to out/ as CSV and PNG.
#
# `cargo xtask dist` builds the FMU library and the tendon-joint binary in one release build (one
# feature resolution, so zenoh compiles once); the binary is then run directly, since a second
# cargo invocation for the binary alone could resolve features differently and rebuild.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
case "$CARGO_TARGET_DIR" in /*) ;; *) CARGO_TARGET_DIR="$PWD/$CARGO_TARGET_DIR" ;; esac
bash scripts/setup.sh
cargo xtask dist
mkdir -p out
bin="$CARGO_TARGET_DIR/release/tendon-joint"
"$bin" layout --plot out/workspace.png
"$bin" simulate --csv out/simulate.csv --plot out/simulate.png
echo "FMUs: dist/2.0/TendonJoint.fmu dist/3.0/TendonJoint.fmu; results: out/; the tool: $bin"
