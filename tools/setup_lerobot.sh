#!/usr/bin/env bash
# Create (or update) .venv-lerobot: the pinned `lerobot-dataset` environment the export tests
# load exported datasets with (requirements-lerobot.txt says why it is a second venv).
# Called by `make setup` after tools/setup_venv.sh; safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${HIRO_PYTHON:-$(command -v python3.11 || command -v python3)}
VENV=.venv-lerobot
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
echo "setup: installing pinned lerobot-dataset into $VENV"
"$VENV/bin/python" -m pip install --disable-pip-version-check -q -r requirements-lerobot.txt \
  -c requirements-lerobot.lock 2>&1 | { grep -v "^WARNING: Location 'file:///opt/" || true; }
# A CUDA torch would be a multi-GB download and is not what the workspace tests with.
"$VENV/bin/python" -c 'import torch, sys; sys.exit(0 if torch.version.cuda is None else
  "setup: .venv-lerobot got a CUDA torch " + torch.__version__)'
touch "$VENV/.hiro-setup"
