"""CommandHandlers: the command callbacks the driver and the simulator share (messages in, the
controller's counters and one log line per reason out)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from hiro_driver.command_handlers import AtClock, CommandHandlers
from hiro_driver.controller import ControllerConfig, HandController, Mode
from hiro_driver.limits import default_limits
from hiro_msgs_py.conversions import array_to_joint_step
from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS


class Log:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str) -> None:
        self.lines.append(text)


def position_controller() -> HandController:
    ctrl = HandController(ControllerConfig(), default_limits())
    ctrl.set_mode(Mode.POSITION, 0.0, default_limits().clip(np.full(NUM_JOINTS, 0.2)))
    return ctrl


def test_accepted_commands_reach_the_controller_at_the_clock_time() -> None:
    ctrl = position_controller()
    handlers = CommandHandlers(AtClock(ctrl, lambda: 1.25), ctrl.rejected, Log())
    before = ctrl.targets.copy()
    handlers.on_joint_command(JointState(name=[JOINT_NAMES[4]], position=[0.3]))
    assert ctrl.targets[4] == 0.3
    assert np.array_equal(np.delete(ctrl.targets, 4), np.delete(before, 4))  # a subset
    handlers.on_joint_step(array_to_joint_step(np.arange(NUM_JOINTS) == 0))
    assert ctrl.targets[0] > before[0]
    assert not ctrl.rejected


def test_at_clock_passes_the_clock_time() -> None:
    calls: list[tuple[str, float]] = []

    class Recorder:
        def set_joint_targets(self, positions: object, now: float, present: object) -> None:
            calls.append(("targets", now))

        def step(self, steps: object, now: float) -> None:
            calls.append(("step", now))

        def set_pwm(self, duties: object, now: float) -> None:
            calls.append(("pwm", now))

    times = iter([1.0, 2.5, 4.0])
    sink = AtClock(Recorder(), lambda: next(times))
    sink.set_joint_targets(np.zeros(NUM_JOINTS), np.ones(NUM_JOINTS, bool))
    sink.step(np.zeros(NUM_JOINTS))
    sink.set_pwm(np.zeros(NUM_JOINTS))
    assert calls == [("targets", 1.0), ("step", 2.5), ("pwm", 4.0)]


def test_rejections_counted_by_reason_and_logged_once_per_reason() -> None:
    ctrl = position_controller()
    log = Log()
    handlers = CommandHandlers(AtClock(ctrl, lambda: 2.0), ctrl.rejected, log)
    for _ in range(3):
        handlers.on_joint_command(JointState(name=["no_such_joint"], position=[0.1]))
    handlers.on_joint_command(JointState(name=list(JOINT_NAMES[:2]), position=[0.1]))  # 2 names, 1 value
    handlers.on_pwm(Float64MultiArray(data=[0.1] * 3))
    handlers.on_pwm(Float64MultiArray(data=[0.1] * NUM_JOINTS))  # PWM while in POSITION
    assert ctrl.rejected["unknown_names"] == 3
    assert ctrl.rejected["wrong_shape"] == 2  # 2 names with 1 position, 3 duties
    assert ctrl.rejected["wrong_mode"] == 1  # counted by the controller itself
    reasons = [line.split("(", 1)[1].split(")", 1)[0] for line in log.lines]
    assert sorted(reasons) == sorted(set(reasons))  # one line per reason
    assert {"unknown_names", "wrong_shape", "wrong_mode"} <= set(reasons)


def test_count_is_for_rejections_the_controller_did_not_see() -> None:
    rejected: Counter[str] = Counter()
    handlers = CommandHandlers(AtClock(position_controller(), lambda: 0.0), rejected, Log())
    handlers.count(ValueError("rail target 2 m"), "rail_out_of_range")
    handlers.count(ValueError("rail target 3 m"), "rail_out_of_range")
    assert rejected == Counter({"rail_out_of_range": 2})


def test_ternary_steps_lower_and_raise_and_binary_messages_still_raise() -> None:
    from hiro_driver.errors import CommandRejected
    from hiro_interfaces.msg import JointStep
    from hiro_msgs_py.conversions import joint_step_to_signed
    from hiro_msgs_py.errors import JointValueError
    from hiro_msgs_py.joints import JOINT_STEP_RAD

    ctrl = position_controller()
    handlers = CommandHandlers(AtClock(ctrl, lambda: 1.0), ctrl.rejected, Log())
    before = ctrl.targets.copy()
    signed = np.zeros(NUM_JOINTS, dtype=np.int8)
    signed[[1, 5]], signed[[2, 9]] = 1, -1
    msg = array_to_joint_step(signed)
    assert list(msg.direction) == [(-1 if s < 0 else 1) for s in signed]
    np.testing.assert_array_equal(joint_step_to_signed(msg), signed)
    handlers.on_joint_step(msg)
    np.testing.assert_allclose(ctrl.targets - before, signed * JOINT_STEP_RAD, atol=1e-12)
    # a binary (paper) message has no direction and raises every true joint, as before
    binary = array_to_joint_step(signed > 0)
    assert len(binary.direction) == 0
    handlers.on_joint_step(binary)
    np.testing.assert_allclose(ctrl.targets - before, (signed + (signed > 0)) * JOINT_STEP_RAD, atol=1e-12)
    # a lowering step stops at the lower limit
    for _ in range(400):
        handlers.on_joint_step(array_to_joint_step(-np.ones(NUM_JOINTS, dtype=np.int8)))
    np.testing.assert_allclose(ctrl.targets, default_limits().lower)
    assert not ctrl.rejected
    # bad directions are refused with the reason and counted, nothing moves
    bad = JointStep(name=list(JOINT_NAMES), step=[True] * NUM_JOINTS, direction=[2] * NUM_JOINTS)
    short = JointStep(name=list(JOINT_NAMES), step=[True] * NUM_JOINTS, direction=[1, -1])
    held = ctrl.targets.copy()
    for m, text in ((bad, "must be \\+1 or -1"), (short, "2 directions for 15 names")):
        with pytest.raises(JointValueError, match=text):
            joint_step_to_signed(m)
        handlers.on_joint_step(m)
    assert ctrl.rejected["unknown_names"] == 2
    np.testing.assert_array_equal(ctrl.targets, held)
    with pytest.raises(CommandRejected, match="-1, 0 or \\+1"):
        ctrl.step(np.full(NUM_JOINTS, 2), 1.0)


def test_handlers_tell_a_malformed_message_from_a_refused_one() -> None:
    """False only for what is malformed itself (the simulator's lockstep gate then keeps the
    frame waiting); a well-formed command refused for the controller's state or limits is True."""
    ctrl = position_controller()
    handlers = CommandHandlers(AtClock(ctrl, lambda: 1.0), ctrl.rejected, Log())
    assert handlers.on_joint_command(JointState(name=["index_pip"], position=[0.3])) is True
    assert handlers.on_joint_command(JointState(name=["index_pip"], position=[99.0])) is True  # out of range
    assert handlers.on_joint_command(JointState(name=["index_pip"], position=[float("nan")])) is False
    assert handlers.on_joint_command(JointState(name=["nope"], position=[0.3])) is False
    assert handlers.on_joint_command(JointState(name=["index_pip"], position=[])) is False
    assert handlers.on_joint_step(array_to_joint_step(np.zeros(NUM_JOINTS, dtype=bool))) is True
    step = array_to_joint_step(np.ones(NUM_JOINTS, dtype=bool))
    step.direction = [5] * NUM_JOINTS
    assert handlers.on_joint_step(step) is False
    ctrl.set_mode(Mode.DISARMED, 2.0)
    assert handlers.on_joint_step(array_to_joint_step(np.ones(NUM_JOINTS, dtype=bool))) is True  # wrong mode
    assert ctrl.rejected == Counter(
        {"out_of_range": 1, "non_finite": 1, "unknown_names": 2, "wrong_shape": 1, "wrong_mode": 1}
    ), ctrl.rejected
