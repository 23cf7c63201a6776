#!/usr/bin/env bash
# Every test of tendon-joint: formatting, lints, the Rust tests, and the Python (fmpy) tests of the
# FMUs. This is the README's test command; .ci/run calls it.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
bash scripts/setup.sh
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings
echo "== cargo xtask dist (the FMUs the tests load)"
cargo xtask dist
echo "== cargo test"
cargo test --workspace
if [ -f scripts/python-tests.sh ]; then
  echo "== python tests (fmpy)"
  bash scripts/python-tests.sh
fi
