"""Hostile input over DDS to the installed ``driver`` (on the pty of ``mcu_emulator``).

Every subscription (``joint_command``, ``joint_step``, ``pwm_command``) and the ``set_mode``
service get fixed edge cases and Hypothesis-drawn ones, each with exactly one defect.  Each
must be refused and counted under its reason in ``/diagnostics`` (the per-reason deltas equal
the cases sent), logged once per reason, reach neither the targets nor the board's PWM (the
emulator's PWM log, the measured joints), and the driver must still serve a valid command
right after.  ``pytest -s`` prints the cases tried.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hiro_driver.limits import default_limits
from hiro_msgs_py import topics
from hiro_msgs_py.joints import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
from hiro_msgs_py.qos import COMMAND_QOS

from .cases import (
    HYPOTHESIS,
    NAME_TEXT,
    NON_FINITE,
    STAMPS,
    Case,
    Tally,
    draw_all,
    fixed_joint_state_cases,
    joint_state_cases,
    stamp,
)
from .rigs import DriverRig, matched_publisher, publish_all, start_driver_rig

pytestmark = pytest.mark.e2e

TALLY = Tally("driver")
HELD_DEG = 2.0
"""How far a held joint may wander (sensor noise, PID) while hostile commands arrive."""


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


@pytest.fixture(scope="module")
def rig(module_start_exe: Any, module_ros_node: Any, tmp_path_factory: pytest.TempPathFactory) -> DriverRig:
    """One driver for the module (its counters are compared as deltas, its log per process)."""
    return start_driver_rig(module_start_exe, module_ros_node, tmp_path_factory.mktemp("driver"))


def send_and_check_counted(rig: DriverRig, pub: Any, cases: list[Case]) -> float:
    """Publish the cases; assert each was refused under its reason and logged once per reason.
    Returns the time the first one left."""
    before = rig.rejected()
    total_before = rig.diag.count("commands_rejected")
    t0 = time.monotonic()
    publish_all(rig.ros, pub, [c.msg for c in cases])
    rig.diag.wait(
        lambda d: int(d["commands_rejected"]) >= total_before + len(cases), what=f"{len(cases)} more rejections"
    )
    rig.ros.spin_for(2.0 / 5.0)  # one more report: nothing counted twice or late
    after = rig.rejected()
    delta = {r: after.get(r, 0) - before.get(r, 0) for r in after}
    expected = Counter(c.reason for c in cases)
    assert {r: n for r, n in delta.items() if n} == dict(expected)
    out = rig.driver.output()
    for reason in expected:
        assert out.count(f"command rejected ({reason})") == 1, reason  # throttled: once per reason
    return t0


def assert_held(rig: DriverRig, q0: np.ndarray, since: float) -> None:
    moved = max(float(np.max(np.abs(q - q0))) for t, q in rig.states if t >= since)
    assert math.degrees(moved) < HELD_DEG, f"the hand moved {math.degrees(moved):.1f} deg under hostile commands"


def wait_reaches(rig: DriverRig, joint: str, goal: float, publish: Any, timeout: float = 8.0) -> None:
    i = JOINT_INDEX[joint]
    deadline = time.monotonic() + timeout
    while abs(rig.position()[i] - goal) > 0.05:
        if time.monotonic() > deadline:
            pytest.fail(f"{joint} never reached {goal} (at {rig.position()[i]:.3f}): the driver stopped serving")
        publish()
        rig.ros.spin_for(0.02)


def test_joint_command(rig: DriverRig) -> None:
    from sensor_msgs.msg import JointState

    rig.enter(2)
    pub = matched_publisher(rig.ros, JointState, topics.JOINT_COMMAND, COMMAND_QOS)
    lim = default_limits()
    cases = fixed_joint_state_cases(lim.lower, lim.upper, subset_ok=True)
    cases += draw_all(joint_state_cases(lim.lower, lim.upper, subset_ok=True))
    rig.ros.spin_for(0.3)
    q0 = rig.position().copy()
    t0 = send_and_check_counted(rig, pub, cases)
    assert_held(rig, q0, t0)
    duties = [m for _, m in rig.emu("pwm_log", since=t0)["log"]]
    print(f"\njoint_command: {len(cases)} hostile, max |duty| while holding {max(duties):.3f}")
    TALLY.add("joint_command", len(cases))

    goal = float(lim.lower[JOINT_INDEX["index_pip"]] + 0.5 * (lim.upper - lim.lower)[JOINT_INDEX["index_pip"]])
    valid = JointState(name=["index_pip"], position=[goal])
    wait_reaches(rig, "index_pip", goal, lambda: pub.publish(valid))
    assert rig.driver.running()


def joint_step(names: list[str], steps: list[bool], stamp_kind: str = "zero") -> Any:
    from hiro_interfaces.msg import JointStep

    msg = JointStep(name=names, step=steps)
    msg.header.stamp = stamp(stamp_kind)
    return msg


@st.composite
def joint_step_cases(draw: Any) -> Case:
    """All steps true (an accepted one raises every target); one defect in the names/sizes."""
    names = list(draw(st.permutations(JOINT_NAMES)))
    kind = draw(st.sampled_from(("unknown", "duplicate", "missing", "length")))
    if kind == "unknown":
        names.insert(draw(st.integers(0, NUM_JOINTS)), draw(NAME_TEXT.filter(lambda s: s not in JOINT_NAMES)))
        steps = [True] * len(names)
    elif kind == "duplicate":
        names.append(names[draw(st.integers(0, NUM_JOINTS - 1))])
        steps = [True] * len(names)
    elif kind == "missing":
        names = names[: draw(st.integers(0, NUM_JOINTS - 1))]
        steps = [True] * len(names)
    else:
        steps = [True] * draw(st.integers(0, 40).filter(lambda n: n != NUM_JOINTS))
    return Case(f"step_{kind}", joint_step(names, steps, draw(STAMPS)), "unknown_names")


def test_joint_step(rig: DriverRig) -> None:
    from hiro_interfaces.msg import JointStep

    rig.enter(2)
    pub = matched_publisher(rig.ros, JointStep, topics.JOINT_STEP, COMMAND_QOS)
    names = list(JOINT_NAMES)
    fixed = [
        Case("empty", joint_step([], []), "unknown_names"),
        Case("names_no_steps", joint_step(names, []), "unknown_names"),
        Case("steps_no_names", joint_step([], [True] * NUM_JOINTS, "future"), "unknown_names"),
        Case("1000_steps", joint_step(names, [True] * 1000), "unknown_names"),
        Case("duplicated", joint_step([names[0]] * NUM_JOINTS, [True] * NUM_JOINTS), "unknown_names"),
        Case("14_of_15", joint_step(names[:14], [True] * 14, "now"), "unknown_names"),
    ]
    cases = fixed + draw_all(joint_step_cases())
    rig.ros.spin_for(0.3)
    q0 = rig.position().copy()
    t0 = send_and_check_counted(rig, pub, cases)
    assert_held(rig, q0, t0)  # ~80 accepted all-true steps would have raised every joint 80 deg
    TALLY.add("joint_step", len(cases))

    i = JOINT_INDEX["index_pip"]
    start = float(rig.position()[i])
    valid = joint_step(names, [n == "index_pip" for n in names])
    publish_all(rig.ros, pub, [valid] * 20, gap_s=0.01)
    goal = min(start + math.radians(20), float(default_limits().upper[i]))
    wait_reaches(rig, "index_pip", goal, lambda: pub.publish(JointStep(name=names, step=[False] * NUM_JOINTS)))


@st.composite
def pwm_cases(draw: Any) -> Case:
    from std_msgs.msg import Float64MultiArray

    kind = draw(st.sampled_from(("length", "non_finite", "out_of_range")))
    duties = draw(st.lists(st.floats(-0.5, 0.5), min_size=NUM_JOINTS, max_size=NUM_JOINTS))
    if kind == "length":
        n = draw(st.integers(0, 64).filter(lambda n: n != NUM_JOINTS))
        duties = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=n, max_size=n))
        reason = "wrong_shape"
    elif kind == "non_finite":
        duties[draw(st.integers(0, NUM_JOINTS - 1))] = draw(st.sampled_from(NON_FINITE))
        reason = "non_finite"
    else:
        big = draw(st.floats(1.0, 1e300, exclude_min=True))
        duties[draw(st.integers(0, NUM_JOINTS - 1))] = big if draw(st.booleans()) else -big
        reason = "out_of_range"
    return Case(f"pwm_{kind}", Float64MultiArray(data=duties), reason)


def test_pwm_command(rig: DriverRig) -> None:
    from std_msgs.msg import Float64MultiArray

    rig.enter(3)
    pub = matched_publisher(rig.ros, Float64MultiArray, topics.PWM_COMMAND, COMMAND_QOS)

    def pwm(data: list[float]) -> Any:
        return Float64MultiArray(data=data)

    zeros = [0.0] * NUM_JOINTS
    fixed = [
        Case("empty", pwm([]), "wrong_shape"),
        Case("14", pwm([0.5] * 14), "wrong_shape"),
        Case("16", pwm([0.5] * 16), "wrong_shape"),
        Case("1000", pwm([0.5] * 1000), "wrong_shape"),
        Case("nan", pwm([math.nan] * NUM_JOINTS), "non_finite"),
        Case("+inf", pwm([math.inf, *zeros[1:]]), "non_finite"),
        Case("-inf", pwm([*zeros[1:], -math.inf]), "non_finite"),
        Case("1.5", pwm([1.5, *zeros[1:]]), "out_of_range"),
        Case("-1.0001", pwm([*zeros[1:], -1.0001]), "out_of_range"),
        Case("max_float", pwm([1.7976931348623157e308] * NUM_JOINTS), "out_of_range"),
    ]
    cases = fixed + draw_all(pwm_cases())
    t0 = send_and_check_counted(rig, pub, cases)
    log = rig.emu("pwm_log", since=t0)["log"]
    assert log and max(m for _, m in log) == 0.0, "a hostile duty reached the board"
    TALLY.add("pwm_command", len(cases))

    valid = pwm([0.2 if n == "index_pip" else 0.0 for n in JOINT_NAMES])
    t1 = time.monotonic()
    publish_all(rig.ros, pub, [valid] * 30, gap_s=0.01)
    rig.ros.spin_for(0.1)
    log = rig.emu("pwm_log", since=t1)["log"]
    assert any(m == pytest.approx(0.2) for _, m in log), "the driver stopped serving pwm_command"


def test_set_mode(rig: DriverRig) -> None:
    from hiro_interfaces.srv import SetMode

    rig.enter(SetMode.Request.MODE_POSITION)
    modes: list[int] = [4, 5, 9, 127, 128, 254, 255]

    @HYPOTHESIS
    @given(st.integers(4, 255))
    def collect(mode: int) -> None:
        modes.append(mode)

    collect()
    before = rig.rejected().get("bad_mode", 0)
    for mode in modes:
        res = rig.set_mode(mode)
        assert not res.success and "unknown mode" in res.message, (mode, res.message)
        assert res.mode == SetMode.Request.MODE_POSITION  # unchanged
    rig.diag.wait(lambda d: int(d.get("rejected_bad_mode", 0)) >= before + len(modes), what="bad_mode counted")
    assert rig.rejected()["bad_mode"] == before + len(modes)
    assert rig.emu("status")["mode"] == "DRIVE"
    assert rig.driver.output().count("refused: unknown mode") == len(modes)  # one line per refused call
    TALLY.add("set_mode", len(modes))

    res = rig.set_mode(SetMode.Request.MODE_TEACH)
    assert res.success and res.mode == SetMode.Request.MODE_TEACH
    assert rig.ros.spin_until(lambda: rig.emu("status")["mode"] == "TEACH", 5.0)
