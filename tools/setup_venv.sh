#!/usr/bin/env bash
# Create (or update) .venv from the pinned requirements and fix the ROS wheels' CMake exports.
# Called by `make setup`; safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${HIRO_PYTHON:-$(command -v python3.11 || command -v python3)}
if ! "$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
  echo "setup: the ROS 2 Jazzy wheels are built for CPython 3.11; $PY is $("$PY" --version)" >&2
  exit 1
fi
[ -x .venv/bin/python ] || "$PY" -m venv .venv
echo "setup: installing pinned requirements into .venv (first run takes a few minutes)"
# (pip's notes about this machine's unused local indexes are filtered out; errors still show)
.venv/bin/python -m pip install --disable-pip-version-check -q -r requirements.txt -c requirements.lock 2>&1 \
  | { grep -v "^WARNING: Location 'file:///opt/" || true; }
.venv/bin/python tools/fix_wheel_cmake.py .venv
touch .venv/COLCON_IGNORE   # the venv holds package.xml files of its own: colcon must not build them
