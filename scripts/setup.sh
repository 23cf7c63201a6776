#!/usr/bin/env bash
# Installs what a fresh machine lacks for building and testing tendon-joint:
#   - libclang-dev: bindgen (fmi-sys) needs libclang;
#   - fonts-dejavu-core: the font the plots draw their text with.
# Python packages live in .venv, made by scripts/python-tests.sh from tests/python/requirements.txt.
set -euo pipefail
need=()
ldconfig -p 2>/dev/null | grep -q 'libclang' || [ -n "$(ls /usr/lib/llvm-*/lib/libclang*.so* 2>/dev/null)" ] || need+=(libclang-dev)
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
