#!/usr/bin/env bash
# Installs what a fresh machine lacks for building and testing tendon-joint:
#   - libclang-dev: bindgen (fmi-sys) needs libclang;
#   - fonts-dejavu-core: the font the plots draw their text with.
# Python packages live in .venv, made by scripts/python-tests.sh from tests/python/requirements.txt.
set -euo pipefail
need=()
# libclang.so itself (libclang-cpp, which LLVM's dev packages bring, is not what bindgen loads)
ldconfig -p 2>/dev/null | grep -qE 'libclang(-[0-9]+)?\.so ' || need+=(libclang-dev)
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
python3 -c 'import ensurepip, venv' 2>/dev/null || need+=(python3-venv)
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
