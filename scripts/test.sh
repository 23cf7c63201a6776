#!/usr/bin/env bash
# Every test of tendon-joint: formatting, lints (clippy -D warnings on every target), the Rust
# tests, and the Python (fmpy) tests of the FMUs. This is the README's test command; .ci/run
# calls it.
#
# One release build serves the lints, the FMUs and the tests. Clippy runs as the compiler of the
# workspace's own crates (RUSTC_WORKSPACE_WRAPPER=clippy-driver, as `cargo clippy` does, but
# compiling instead of only checking), so the lints need no separate build of the dependencies,
# and every dependency, zenoh above all, compiles once, in the profile the FMUs ship with.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
case "$CARGO_TARGET_DIR" in /*) ;; *) CARGO_TARGET_DIR="$PWD/$CARGO_TARGET_DIR" ;; esac
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
bash scripts/setup.sh
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== the core's documentation, links checked"
RUSTDOCFLAGS="-D warnings" cargo doc --quiet -p tendon_joint --no-deps --features files,parallel,calibration
RUSTC_WORKSPACE_WRAPPER="$(rustc --print sysroot)/bin/clippy-driver"
export RUSTC_WORKSPACE_WRAPPER
# clippy-driver reads its lint flags from CLIPPY_ARGS, each followed by this separator
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
echo "== cargo xtask dist (the FMUs the tests load; clippy -D warnings on the crates it builds)"
cargo xtask dist
echo "== build every target of the workspace in release, linted (clippy -D warnings)"
cargo test --release --workspace --all-targets --no-run
echo "== cargo test --release --workspace"
cargo test --release --workspace
if [ -f scripts/python-tests.sh ]; then
  echo "== python tests (fmpy; the tendon_joint package, its Dask sweep and the tour notebook)"
  bash scripts/python-tests.sh
fi
echo "== fuzz targets, 30 s each from their committed seeds, after replaying every kept crash input (scripts/fuzz.sh)"
# a corpus of its own for each run: the grown corpus of the long runs (in ~/.cache) holds slow
# inputs (README, "Fuzzing and memory checks") that would make a 30 s run neither 30 s nor repeatable
fuzz_corpus=$(mktemp -d)
FUZZ_CORPUS="$fuzz_corpus" bash scripts/fuzz.sh
rm -rf "$fuzz_corpus"
