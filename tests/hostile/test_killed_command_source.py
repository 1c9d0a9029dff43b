"""The policy killed while the hand is in POSITION: a real publisher process commanding the
installed ``driver`` (on ``mcu_emulator``) is SIGKILLed; the controller's command watchdog
trips after ``command_timeout_s`` and applies the configured ``position_watchdog_action``:
``hold`` keeps the last targets (the hand stays where it was sent), ``zero`` puts every duty
to 0 on the board.  A new command source takes over afterwards."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hiro_msgs_py import topics
from hiro_msgs_py.joints import JOINT_INDEX
from hiro_msgs_py.qos import COMMAND_QOS

from .rigs import HandRig, matched_publisher, start_driver_rig

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]
GOAL = 0.8  # index_pip, rad
TIMEOUT_S = 0.25


def start_publisher(tmp_path: Path, **targets: float) -> tuple[subprocess.Popen[bytes], Path]:
    log = tmp_path / "command_publisher.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "tests.hostile.command_publisher", *(f"{k}={v}" for k, v in targets.items())],
            cwd=REPO,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    return proc, log


def kill_group(proc: subprocess.Popen[bytes]) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(10)


@pytest.mark.parametrize("action", ["hold", "zero"])
def test_policy_killed_in_position(action: str, start_exe: Any, ros_node: Any, tmp_path: Path) -> None:
    from sensor_msgs.msg import JointState

    # a 0.25 s timeout (default 0.05): a command delayed on this loaded machine must not trip it
    # before the kill; the trip after the kill is what is tested
    params = [f"position_watchdog_action:={action}", f"command_timeout_s:={TIMEOUT_S}"]
    rig: HandRig = start_driver_rig(start_exe, ros_node, tmp_path, params)
    rig.enter(2)
    i = JOINT_INDEX["index_pip"]
    proc, log = start_publisher(tmp_path, index_pip=GOAL)
    try:
        deadline = time.monotonic() + 30.0
        while "MATCHED" not in log.read_text() or abs(rig.position()[i] - GOAL) > 0.03:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the command publisher never drove index_pip to {GOAL}: {log.read_text()[-2000:]}")
            rig.ros.spin_for(0.05)
        trips0 = rig.diag.count("watchdog_trips")  # a loaded machine may delay a command > 50 ms
        t_kill = time.monotonic()
        kill_group(proc)
    finally:
        if proc.poll() is None:
            kill_group(proc)

    d = rig.diag.wait(lambda d: d["watchdog_active"] == "True", what="the watchdog tripped")
    assert int(d["watchdog_trips"]) > trips0 and d["mode"] == "POSITION"
    n = len(rig.diag.history)
    rig.ros.spin_for(2.0)
    reports = rig.diag.history[n:]
    assert reports and all(r["watchdog_active"] == "True" and r["mode"] == "POSITION" for r in reports)
    assert len({r["watchdog_trips"] for r in reports}) == 1  # tripped once after the kill, not per period
    after = [m for t, m in rig.emu("pwm_log", since=t_kill + TIMEOUT_S + 0.3)["log"]]
    held = [q[i] for t, q in rig.states if t > t_kill]
    print(f"\n{action}: {len(after)} PWM frames after the kill, max |duty| {max(after):.3f}; index_pip {held[-1]:.3f}")
    if action == "hold":
        # the PID keeps the last target: index_pip stays at the goal for the 2 s
        assert max(abs(q - GOAL) for q in held) < math.radians(2.0)
    else:
        assert after and max(after) == 0.0, "duties after the zero watchdog"

    # a new command source takes over
    pub = matched_publisher(rig.ros, JointState, topics.JOINT_COMMAND, COMMAND_QOS)
    goal = 0.4
    deadline = time.monotonic() + 10.0
    while abs(rig.position()[i] - goal) > 0.03:
        if time.monotonic() > deadline:
            pytest.fail(f"index_pip never reached {goal} after the watchdog: {rig.position()[i]:.3f}")
        pub.publish(JointState(name=["index_pip"], position=[goal]))
        rig.ros.spin_for(0.02)
    assert rig.proc.running()
