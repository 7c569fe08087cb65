#!/usr/bin/env bash
# Creates .venv and installs the project (CPU torch pinned first so no CUDA build is pulled),
# then makes sure the Mesa GL libraries MuJoCo renders with are present.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PY=${PYTHON:-python3}

die() { echo "setup: $*" >&2; exit 1; }

command -v "$PY" >/dev/null || die "no $PY on PATH; install Python >= 3.11"
"$PY" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
  || die "$("$PY" --version) is too old; IntentReact needs Python >= 3.11"

# Mesa GL for offscreen MuJoCo (EGL on llvmpipe, OSMesa as fallback).
GL_PKGS="libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6"
missing=""
if command -v dpkg-query >/dev/null; then
  for p in $GL_PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
  done
fi
if [ -n "$missing" ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing Mesa GL packages:$missing"
    (apt-get install -y --no-install-recommends $missing >/dev/null 2>&1 \
      || { apt-get update >/dev/null && apt-get install -y --no-install-recommends $missing >/dev/null; }) \
      || die "apt-get could not install$missing"
  else
    die "the simulator needs Mesa GL; run: sudo apt-get install -y$missing"
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  "$PY" -m venv "$VENV" || die "could not create $VENV (Debian: apt-get install python3-venv)"
fi
"$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
# torch first, pinned: an unpinned torch resolves to a multi-GB CUDA build.
"$VENV/bin/python" -m pip install -q "torch==2.13.0" || die "pip could not install torch==2.13.0"
"$VENV/bin/python" -m pip install -q -e ".[dev]" || die "pip could not install the project"
touch "$VENV/.installed"
echo "setup: ready ($VENV)"
