#!/usr/bin/env bash
# Runs the fuzz targets of fuzz/ (cargo fuzz, libFuzzer, AddressSanitizer, nightly toolchain) for
# a bounded time each, from their committed seeds and the inputs of every crash found so far
# (fuzz/regressions/<target>, replayed first), and prints one JSON line per target: runs,
# coverage, corpus size, crashes. Exits non-zero when a target crashes, hangs (-timeout) or
# leaks.
#
#   scripts/fuzz.sh                       every target, 30 s each (what CI runs)
#   scripts/fuzz.sh --seconds 1800 fmi_api
#
# The growing corpus lives in $FUZZ_CORPUS (default $HOME/.cache/tendon-joint/fuzz-corpus), the
# build in $HOME/.cache/tendon-joint/fuzz-target; a crash's input is written to fuzz/artifacts/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=30
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ ${#targets[@]} -gt 0 ] || targets=(state_format payloads layout_files fmi_api recordings)
# the fuzz build is the nightly toolchain's, in its own target directory; the project's clippy
# wrapper (scripts/test.sh) is the stable toolchain's and stays out of it
unset RUSTC_WORKSPACE_WRAPPER CLIPPY_ARGS
export CARGO_TARGET_DIR="$HOME/.cache/tendon-joint/fuzz-target"
corpus_root="${FUZZ_CORPUS:-$HOME/.cache/tendon-joint/fuzz-corpus}"
rustup toolchain list | grep -q '^nightly' || { echo "fuzz: the nightly toolchain is missing (rustup toolchain install nightly)" >&2; exit 1; }
command -v cargo-fuzz > /dev/null || cargo install --locked cargo-fuzz
cargo +nightly fuzz build --release 2>&1 | grep -vE '^\s+(Compiling|Finished|Blocking)' || true
status=0
for t in "${targets[@]}"; do
  corpus="$corpus_root/$t"
  mkdir -p "$corpus" "fuzz/regressions/$t" "fuzz/seeds/$t"
  log=$(mktemp)
  # every crash found so far must stay fixed
  if [ -n "$(ls -A "fuzz/regressions/$t")" ]; then
    if ! cargo +nightly fuzz run --release "$t" "fuzz/regressions/$t" -- -runs=0 > "$log" 2>&1; then
      echo "fuzz: $t fails on a kept regression input:" >&2; tail -30 "$log" >&2; status=1; continue
    fi
  fi
  rc=0
  cargo +nightly fuzz run --release "$t" "$corpus" "fuzz/seeds/$t" -- \
    -max_total_time="$seconds" -timeout=25 -rss_limit_mb=4096 -print_final_stats=1 > "$log" 2>&1 || rc=$?
  python3 - "$t" "$seconds" "$rc" "$log" "$corpus" <<'PY'
import json, re, sys, os
t, seconds, rc, log, corpus = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
text = open(log, errors="replace").read()
stat = lambda k: int(m.group(1)) if (m := re.search(r"stat::%s:\s+(\d+)" % k, text)) else None
done = re.findall(r"#(\d+)\s+DONE\s+cov: (\d+) ft: (\d+) corp: (\d+)", text)
print(json.dumps({
    "target": t, "seconds": seconds, "runs": stat("number_of_executed_units"),
    "coverage_edges": int(done[-1][1]) if done else None, "features": int(done[-1][2]) if done else None,
    "corpus": len(os.listdir(corpus)), "crashes": 0 if rc == 0 else 1, "exit": rc,
}))
PY
  if [ "$rc" -ne 0 ]; then
    echo "fuzz: $t failed (exit $rc):" >&2; grep -E "panicked|ERROR|SUMMARY|artifact" "$log" | head -20 >&2; status=1
  fi
  rm -f "$log"
done
exit $status
