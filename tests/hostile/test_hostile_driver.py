"""Hostile input over DDS to the installed ``driver`` (on the pty of ``mcu_emulator``).

Every subscription (``joint_command``, ``joint_step``, ``pwm_command``) and the ``set_mode``
service get fixed edge cases and Hypothesis-drawn ones, each with exactly one defect.  Each
must be refused and counted under its reason in ``/diagnostics`` (the per-reason deltas equal
the cases sent), logged once per reason, reach neither the targets nor the board's PWM (the
emulator's PWM log, the measured joints), and the driver must still serve a valid command
right after.  ``pytest -s`` prints the cases tried.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from .cases import Tally
from .rigs import (
    HandRig,
    exercise_joint_command,
    exercise_joint_step,
    exercise_pwm,
    exercise_set_mode,
    start_driver_rig,
)

pytestmark = pytest.mark.e2e

TALLY = Tally("driver")
HELD_DEG = 2.0
"""How far a held joint may wander (sensor noise, PID) while hostile commands arrive."""
BOARD_MODE = {"POSITION": "DRIVE", "TEACH": "TEACH"}
"""The emulated board's mode for each controller mode."""


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


@pytest.fixture(scope="module")
def rig(module_start_exe: Any, module_ros_node: Any, tmp_path_factory: pytest.TempPathFactory) -> HandRig:
    """One driver for the module (its counters are compared as deltas, its log per process)."""
    return start_driver_rig(module_start_exe, module_ros_node, tmp_path_factory.mktemp("driver"))


def test_joint_command(rig: HandRig) -> None:
    def duties_while_held(t0: float) -> None:
        duties = [m for _, m in rig.emu("pwm_log", since=t0)["log"]]
        print(f"\njoint_command: max |duty| while holding {max(duties):.3f}")

    TALLY.add("joint_command", exercise_joint_command(rig, HELD_DEG, duties_while_held))


def test_joint_step(rig: HandRig) -> None:
    TALLY.add("joint_step", exercise_joint_step(rig, HELD_DEG))


def test_pwm_command(rig: HandRig) -> None:
    def no_duty(t0: float) -> None:
        log = rig.emu("pwm_log", since=t0)["log"]
        assert log and max(m for _, m in log) == 0.0, "a hostile duty reached the board"

    def duty(t1: float) -> None:
        log = rig.emu("pwm_log", since=t1)["log"]
        assert any(m == pytest.approx(0.2) for _, m in log), "the driver stopped serving pwm_command"

    TALLY.add("pwm_command", exercise_pwm(rig, no_duty, duty))


def test_set_mode(rig: HandRig) -> None:
    TALLY.add("set_mode", exercise_set_mode(rig, lambda mode: rig.emu("status")["mode"] == BOARD_MODE[mode]))
