#!/usr/bin/env bash
# Static checks of the workspace (`make lint`; also run by tests/test_static_checks.py):
# ruff (style, imports, bugbear; pyproject.toml [tool.ruff]) over every Python file we own, the
# formatter's check (`ruff format` applies it), and mypy (pyproject.toml [tool.mypy]: --strict
# for hiro_msgs_py, hiro_kinematics, hiro_teach and hiro_bc) over the packages, tools and benchmarks.
set -euo pipefail
cd "$(dirname "$0")/.."
py=.venv/bin/python
"$py" -m ruff check hiro_* tests bench tools conftest.py
"$py" -m ruff format --check hiro_* tests bench tools conftest.py
"$py" -m mypy hiro_*/hiro_* tools bench
