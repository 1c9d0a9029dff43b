"""`set_mode` switches a running driver's mode from the shell (no ros2cli needed)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import Any

import pytest

from tests.harness import executable_path

pytestmark = pytest.mark.e2e


def set_mode(*args: str) -> subprocess.CompletedProcess[str]:
    path = executable_path("hiro_driver", "set_mode")
    return subprocess.run([str(path), *args], capture_output=True, text=True, timeout=60)


def test_set_mode_against_the_emulated_board(start_exe: Any, tmp_path: Path) -> None:
    link = str(tmp_path / "mcu")
    start_exe("hiro_driver", "mcu_emulator", ["--link", link, "--seed", "3"], ready=r"mcu_emulator: ready")
    driver = start_exe(
        "hiro_driver",
        "driver",
        ["--ros-args", "-p", f"port:={link}", "-p", "link_timeout_s:=1.0"],
        ready=r"board connected",
    )
    teach = set_mode("teach", "--timeout", "30")
    assert teach.returncode == 0, teach.stdout + teach.stderr + driver.tail()
    assert "ok: mode now teach" in teach.stdout
    back = set_mode("disarmed")
    assert back.returncode == 0 and "mode now disarmed" in back.stdout, back.stdout + back.stderr


def test_no_node_is_a_clear_error() -> None:
    result = set_mode("teach", "--service", "no_such_hand/set_mode", "--timeout", "1")
    assert result.returncode == 2
    assert re.search(r"no node serves /no_such_hand/set_mode", result.stderr), result.stderr


def test_unknown_mode_is_rejected_by_the_parser() -> None:
    result = set_mode("turbo")
    assert result.returncode == 2 and "invalid choice: 'turbo'" in result.stderr
