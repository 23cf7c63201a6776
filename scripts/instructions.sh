#!/usr/bin/env bash
# Instructions per simulated second of the benchmark's two cases (the paper's sine, 10 s: held over
# 1 ms steps, the FMU's case, and as a smooth command), counted by valgrind's callgrind: the same
# count on every run of the same binary, whatever else the machine is doing, where wall-clock
# figures on a shared 2-core machine move by 10-20 % (issue 15).
#
#   scripts/instructions.sh                      bench's defaults (rtol 1e-3, atol 1e-5, auto)
#   scripts/instructions.sh --rtol 1e-4 --atol 1e-6 --method dopri5
#
# Any argument is passed to `tendon-joint bench`. Only the timed call is counted (callgrind's
# --toggle-collect on scenario::replay / replay_smooth): not the command's precomputation, and
# not the 1e-12 reference (bench --no-reference). Prints one JSON object.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
case "$CARGO_TARGET_DIR" in /*) ;; *) CARGO_TARGET_DIR="$PWD/$CARGO_TARGET_DIR" ;; esac
command -v valgrind >/dev/null || { echo "instructions.sh: valgrind is not installed" >&2; exit 1; }
cargo build --release --quiet -p tendon_joint_cli
bin="$CARGO_TARGET_DIR/release/tendon-joint"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
count() { # case, function
    valgrind --tool=callgrind --callgrind-out-file="$out/$1.cg" \
        --toggle-collect="tendon_joint::scenario::$2" \
        "$bin" bench --json --repeat 1 --no-reference --only "$1" "${@:3}" >"$out/$1.json" 2>"$out/$1.log"
    sed -n 's/^summary: //p' "$out/$1.cg"
}
held=$(count held replay "$@")
smooth=$(count smooth replay_smooth "$@")
python3 - "$held" "$smooth" "$out/held.json" <<'EOF'
import json, sys
held, smooth = int(sys.argv[1]), int(sys.argv[2])
bench = json.load(open(sys.argv[3]))
seconds = bench["simulated_s"]
print(json.dumps({
    "scenario": "paper open-loop sine, 10 s (tendon-joint bench)",
    "rtol": bench["rtol"], "atol": bench["atol"], "method": bench["method"],
    "held_1ms": {"instructions": held, "per_simulated_second": held / seconds,
                 "per_1ms_step": held / (seconds / 1e-3)},
    "smooth": {"instructions": smooth, "per_simulated_second": smooth / seconds},
}, indent=2))
EOF
