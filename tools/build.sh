#!/usr/bin/env bash
# colcon build of the whole workspace against .venv (serialised with a lock: several shells
# may build at once).  Called by `make build`.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source .venv/bin/activate
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
exec flock .build.lock colcon --log-base log build --symlink-install \
  --event-handlers console_direct- console_cohesion- status- summary+ \
  --cmake-args -DPython3_EXECUTABLE="$VIRTUAL_ENV/bin/python" "$@"
