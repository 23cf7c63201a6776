#!/usr/bin/env bash
# Memory checks of the FMU library as an importer loads it (fmpy, in Python):
#   1. valgrind memcheck over 200 instantiate / run / free cycles of all eight FMUs
#      (tests/memory/cycles.py), and with --valgrind-pytest over their fmpy tests
#      (tests/python/test_fmu.py and test_controllers.py);
#   2. the fmpy tests and the cycles under AddressSanitizer (with LeakSanitizer): the library built with
#      -Zsanitizer=address on the nightly toolchain, packed into copies of the eight FMUs
#      (dist-asan/), the sanitizer's runtime preloaded into Python.
# It prints, per run, the errors valgrind or the sanitizer reports, split into those whose stack
# runs through the FMU library and the rest (the interpreter's, numpy's), and exits non-zero when
# the FMU library has any invalid read or write, use of uninitialised memory, or bytes definitely
# lost.
#
#   scripts/memcheck.sh [--cycles N] [--quick] [--valgrind-pytest] [--jobs J]
#     --quick            the cycles only, no pytest
#     --valgrind-pytest  the fmpy tests under valgrind too (the sanitizer runs them always), split
#                        into J interleaved groups that run side by side (default: the number of
#                        cores), each in its own valgrind; these look for invalid reads and writes
#                        and leaks, not for uses of uninitialised values (--undef-value-errors=no,
#                        about twice as fast; the cycles keep that check)
set -euo pipefail
cd "$(dirname "$0")/.."
cycles=200
quick=0
vg_pytest=0
jobs=$(nproc)
while [ $# -gt 0 ]; do
  case "$1" in
    --cycles) cycles="$2"; shift 2 ;;
    --quick) quick=1; shift ;;
    --valgrind-pytest) vg_pytest=1; shift ;;
    --jobs) jobs="$2"; shift 2 ;;
    *) echo "memcheck: unknown argument $1" >&2; exit 2 ;;
  esac
done
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/tendon-joint/target}"
bash scripts/setup.sh
command -v valgrind > /dev/null || { echo "memcheck: valgrind is missing" >&2; exit 1; }
PY=.venv/bin/python
[ -x "$PY" ] || { python3 -m venv .venv; }
"$PY" -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
cargo xtask dist > /dev/null
out=$(mktemp -d)
tests=(tests/python/test_fmu.py tests/python/test_controllers.py)
status=0

summarize() {  # summarize NAME XML-OR-LOG-FILES...
  "$PY" - "$@" <<'PY' || status=1
import re, sys, glob, json
import xml.etree.ElementTree as ET
name, files = sys.argv[1], sys.argv[2:]
ours = lambda objs: any(re.search(r"(TendonJoint|OpticalTracker)[A-Za-z]*\.so", o) for o in objs)
count = {"fmu": {}, "other": {}}
lost = {"fmu": 0, "other": 0}
for f in files:
    if f.endswith(".xml"):
        root = ET.parse(f).getroot()
        for e in root.findall("error"):
            kind = e.findtext("kind")
            objs = [fr.findtext("obj") or "" for fr in e.iter("frame")]
            side = "fmu" if ours(objs) else "other"
            count[side][kind] = count[side].get(kind, 0) + 1
            if kind == "Leak_DefinitelyLost":
                lost[side] += int(e.findtext("xwhat/leakedbytes") or 0)
    else:
        for block in open(f, errors="replace").read().split("\n\n"):
            m = re.search(r"ERROR: AddressSanitizer: ([\w-]+)|(Direct|Indirect) leak of (\d+) byte", block)
            if not m:
                continue
            kind = m.group(1) or f"{m.group(2)} leak"
            side = "fmu" if ours(block.splitlines()) else "other"
            count[side][kind] = count[side].get(kind, 0) + 1
            if m.group(3) and m.group(2) == "Direct":
                lost[side] += int(m.group(3))
bad = sum(v for k, v in count["fmu"].items() if k not in ("Leak_PossiblyLost", "Leak_StillReachable", "Indirect leak"))
print(json.dumps({"run": name, "fmu_library": count["fmu"], "fmu_bytes_definitely_lost": lost["fmu"],
                  "elsewhere": count["other"], "elsewhere_bytes_definitely_lost": lost["other"]}))
sys.exit(1 if bad else 0)
PY
}

echo "== $cycles instantiate / run / free cycles without a checker: resident memory and threads flat"
"$PY" tests/memory/cycles.py "$cycles" > "$out/plain-cycles.log" 2>&1 || { tail -20 "$out/plain-cycles.log"; status=1; }
tail -1 "$out/plain-cycles.log"

vg=(valgrind --tool=memcheck --leak-check=full --show-leak-kinds=definite --errors-for-leak-kinds=definite
    --track-origins=no --num-callers=40 --xml=yes)
export PYTHONMALLOC=malloc
if [ "$quick" -eq 0 ] && [ "$vg_pytest" -eq 1 ]; then
  echo "== valgrind: the fmpy tests of all eight FMUs, in $jobs groups side by side"
  # node ids are relative to tests/python (its pytest.ini): made relative to here
  "$PY" -m pytest -q -p no:cacheprovider --collect-only "${tests[@]}" | grep '::' \
    | sed -E 's#^(tests/python/)?#tests/python/#' > "$out/vg-tests.txt"
  echo "$(wc -l < "$out/vg-tests.txt") tests"
  pids=()
  for ((g = 0; g < jobs; g++)); do
    mapfile -t group < <(awk -v g="$g" -v n="$jobs" '(NR - 1) % n == g' "$out/vg-tests.txt")
    [ ${#group[@]} -gt 0 ] || continue
    "${vg[@]}" --undef-value-errors=no --xml-file="$out/vg-pytest-$g.xml" \
      "$PY" -u -m pytest -q -p no:cacheprovider "${group[@]}" > "$out/vg-pytest-$g.log" 2>&1 &
    pids+=($!)
  done
  for ((g = 0; g < ${#pids[@]}; g++)); do
    wait "${pids[$g]}" || { tail -20 "$out/vg-pytest-$g.log"; status=1; }
    tail -1 "$out/vg-pytest-$g.log"
  done
  summarize "valgrind, pytest" "$out"/vg-pytest-*.xml
fi
echo "== valgrind: $cycles instantiate / run / free cycles"
"${vg[@]}" --xml-file="$out/vg-cycles.xml" "$PY" tests/memory/cycles.py "$cycles" --no-rss > "$out/vg-cycles.log" 2>&1 || { tail -20 "$out/vg-cycles.log"; status=1; }
tail -1 "$out/vg-cycles.log"
summarize "valgrind, cycles" "$out/vg-cycles.xml"

echo "== AddressSanitizer: the library built with -Zsanitizer=address (nightly)"
asan_target="$HOME/.cache/tendon-joint/asan-target"
triple=x86_64-unknown-linux-gnu
# no zenoh: the memory checks run with zenoh_mode off, and so the sanitizer build stays small
(unset RUSTC_WORKSPACE_WRAPPER CLIPPY_ARGS
 RUSTFLAGS="-Zsanitizer=address -Zexternal-clangrt" CARGO_TARGET_DIR="$asan_target" \
   cargo +nightly build --quiet --release --target "$triple" -p tendon_joint_fmu --no-default-features --lib)
lib="$asan_target/$triple/release/libTendonJoint.so"
rm -rf dist-asan && cp -r dist dist-asan
"$PY" - "$lib" <<'PY'
import sys, zipfile, pathlib, shutil
lib = pathlib.Path(sys.argv[1]).read_bytes()
for fmu in pathlib.Path("dist-asan").glob("*/*.fmu"):
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename.startswith("binaries/") and item.filename.endswith(".so"):
                data = lib
            zout.writestr(item, data)
    shutil.move(tmp, fmu)
PY
# gcc's AddressSanitizer runtime serves the LLVM instrumentation of the nightly toolchain (the same
# shadow layout and interface version on x86_64 Linux)
asan_rt=$(gcc -print-file-name=libasan.so)
unset PYTHONMALLOC
export TENDON_JOINT_DIST="$PWD/dist-asan"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=0:log_path=$out/asan:detect_odr_violation=0:verify_asan_link_order=0"
export LSAN_OPTIONS="suppressions=$PWD/tests/memory/lsan.supp:print_suppressions=0"
if [ "$quick" -eq 0 ]; then
  LD_PRELOAD="$asan_rt" "$PY" -m pytest -q -p no:cacheprovider "${tests[@]}" > "$out/asan-pytest.log" 2>&1 || { tail -20 "$out/asan-pytest.log"; status=1; }
  tail -1 "$out/asan-pytest.log"
fi
LD_PRELOAD="$asan_rt" "$PY" tests/memory/cycles.py "$cycles" --no-rss > "$out/asan-cycles.log" 2>&1 || { tail -20 "$out/asan-cycles.log"; status=1; }
tail -1 "$out/asan-cycles.log"
shopt -s nullglob
reports=("$out"/asan.*)
summarize "AddressSanitizer + LeakSanitizer" "$out/asan-cycles.log" "${reports[@]}"
unset TENDON_JOINT_DIST
rm -rf dist-asan
echo "reports in $out"
exit $status
