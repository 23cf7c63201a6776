#!/usr/bin/env bash
# Quick start: builds the FMUs (dist/2.0 and dist/3.0) and runs the main job on its built-in
# defaults: the paper's open-loop sine on the prototype joint, written to out/ as CSV and PNG.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
bash scripts/setup.sh
cargo xtask dist
mkdir -p out
cargo run --quiet --release -- layout --plot out/workspace.png
cargo run --quiet --release -- simulate --csv out/simulate.csv --plot out/simulate.png
echo "FMUs: dist/2.0/TendonJoint.fmu dist/3.0/TendonJoint.fmu; results: out/"
