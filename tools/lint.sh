#!/usr/bin/env bash
# Static checks of the workspace (`make lint`; also run by tests/test_static_checks.py):
# ruff (style, imports, bugbear; pyproject.toml [tool.ruff]) over every Python file we own,
# mypy (pyproject.toml [tool.mypy]) over the packages' modules, the tools and the benchmarks.
set -euo pipefail
cd "$(dirname "$0")/.."
py=.venv/bin/python
"$py" -m ruff check hiro_* tests bench tools conftest.py
"$py" -m mypy hiro_*/hiro_* tools bench
