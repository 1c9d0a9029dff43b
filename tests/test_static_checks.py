"""The workspace passes its own static checks (tools/lint.sh: ruff and mypy), so `make test`
fails on a type error or a lint finding the same way it fails on a broken test."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_ruff_and_mypy_pass() -> None:
    result = subprocess.run([str(ROOT / "tools" / "lint.sh")], cwd=ROOT, text=True, capture_output=True, timeout=600)
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
