"""Hostile input over DDS to the installed ``sim`` (realtime, camera off).

The driver's interface (``joint_command``, ``joint_step``, ``pwm_command``, ``set_mode``) gets
exactly the driver's cases and checks (``rigs.exercise_*``: the sim shares the driver's command
handlers); the simulator's own inputs get theirs: ``rail/command`` (non-finite or beyond the
450 mm travel), ``wearer/joint_targets`` (the joint-state cases, in TEACH), ``sim/step`` (only
``stepped``/``lockstep`` time steps on request), ``select_task`` (names of no task).  Each
topic case must be counted under its reason in ``/diagnostics`` (the per-reason deltas equal
the cases sent) and logged once per reason; each must leave the hand (joint_states, the
actuator efforts that the PWM makes) and the rail where they were, and the sim must still
serve a valid message right after.  ``pytest -s`` prints the cases tried.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import strategies as st

from hiro_driver.limits import default_limits
from hiro_msgs_py import topics
from hiro_msgs_py.joints import JOINT_INDEX
from hiro_msgs_py.qos import COMMAND_QOS, STATE_QOS
from hiro_sim.rig_setup import RAIL_TRAVEL_M
from hiro_sim.sim_streams import SIM_STEP
from hiro_sim.tasks import TASKS

from .cases import NAME_TEXT, NON_FINITE, Case, Tally, draw_all, fixed_joint_state_cases, joint_state_cases
from .rigs import (
    HandRig,
    assert_held,
    exercise_joint_command,
    exercise_joint_step,
    exercise_pwm,
    exercise_set_mode,
    matched_publisher,
    send_and_check_counted,
    start_sim_rig,
    wait_reaches,
)

pytestmark = pytest.mark.e2e

TALLY = Tally("sim")
HELD_DEG = 2.0
"""How far a held joint may wander (sensor noise, PID) while hostile commands arrive."""
RESTING_EFFORT = 0.1
"""|joint effort| (N*m, MuJoCo's qfrc_actuator) below which a resting hand's motors have no
duty: a duty u gives 2.352 u at rest (hiro_sim README, Actuation), back-EMF damping adds only
while a joint moves; the smallest fixed hostile
duty (0.5) would give 1.2 N*m."""


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


@pytest.fixture(scope="module")
def rig(module_start_exe: Any, module_ros_node: Any) -> HandRig:
    """One sim for the module (its counters are compared as deltas, its log per process)."""
    return start_sim_rig(module_start_exe, module_ros_node)


def mode_is(rig: HandRig, mode: str) -> bool:
    return rig.diag.last().get("mode") == mode


def efforts_since(rig: HandRig, t: float) -> np.ndarray:
    rows = [e for s, e in rig.efforts if s >= t]
    assert rows, "no joint_states with efforts since the commands"
    return np.array(rows)


def test_joint_command(rig: HandRig) -> None:
    TALLY.add("joint_command", exercise_joint_command(rig, HELD_DEG))


def test_joint_step(rig: HandRig) -> None:
    TALLY.add("joint_step", exercise_joint_step(rig, HELD_DEG))


def test_pwm_command(rig: HandRig) -> None:
    i = JOINT_INDEX["index_pip"]

    def settled() -> bool:  # the last second below half the bound
        recent = [e for t, e in rig.efforts if t >= time.monotonic() - 1.0]
        return len(recent) > 50 and float(np.max(np.abs(recent))) < RESTING_EFFORT / 2

    def settle() -> None:  # limp at zero duty: the springs open the hand, then it rests
        assert rig.ros.spin_until(settled, 10.0), f"the hand never came to rest in PWM: {rig.efforts[-1][1]}"

    def no_duty(t0: float) -> None:
        e = float(np.max(np.abs(efforts_since(rig, t0))))
        assert e < RESTING_EFFORT, f"a hostile duty reached the simulated motors (|effort| {e:.3f} N*m)"

    def duty(t1: float) -> None:
        e = float(np.max(np.abs(efforts_since(rig, t1)[:, i])))  # 2.352 * 0.2 = 0.47 at rest
        assert e > 0.2, f"the sim stopped serving pwm_command (index_pip |effort| at most {e:.3f} N*m)"

    TALLY.add("pwm_command", exercise_pwm(rig, no_duty, duty, settle))


def test_set_mode(rig: HandRig) -> None:
    def is_now(mode: str) -> bool:
        n = len(rig.diag.history)
        return rig.ros.spin_until(lambda: len(rig.diag.history) > n, 5.0) and mode_is(rig, mode)

    TALLY.add("set_mode", exercise_set_mode(rig, is_now))


def rail_cases() -> list[Case]:
    from std_msgs.msg import Float64

    bad = st.one_of(
        st.sampled_from(NON_FINITE),
        st.floats(max_value=0.0, exclude_max=True, allow_nan=False, allow_infinity=False),
        st.floats(min_value=RAIL_TRAVEL_M, exclude_min=True, allow_nan=False, allow_infinity=False),
    )
    fixed = [*NON_FINITE, -1e-9, -0.001, RAIL_TRAVEL_M + 1e-6, 1.0, -1e308, 1.7976931348623157e308]
    return [Case(f"rail_{v!r}", Float64(data=v), "rail_out_of_range") for v in fixed] + draw_all(
        bad.map(lambda v: Case(f"rail_{v!r}", Float64(data=v), "rail_out_of_range"))
    )


def test_rail_command(rig: HandRig, module_ros_node: Any) -> None:
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from hiro_msgs_py.qos import to_rclpy

    rail: list[tuple[float, float]] = []
    module_ros_node.node.create_subscription(
        JointState, topics.RAIL_STATE, lambda m: rail.append((time.monotonic(), m.position[0])), to_rclpy(STATE_QOS)
    )
    pub = matched_publisher(rig.ros, Float64, topics.RAIL_COMMAND, COMMAND_QOS)
    assert rig.ros.spin_until(lambda: len(rail) > 5, 10.0), "no rail/state"
    p0 = rail[-1][1]
    cases = rail_cases()
    t0 = send_and_check_counted(rig, pub, cases)
    moved = max(abs(p - p0) for t, p in rail if t >= t0)
    assert moved < 1e-3, f"the rail moved {moved * 1e3:.1f} mm under hostile commands"
    TALLY.add("rail/command", len(cases))

    goal = p0 + 0.02 if p0 < RAIL_TRAVEL_M / 2 else p0 - 0.02
    pub.publish(Float64(data=goal))
    assert rig.ros.spin_until(lambda: abs(rail[-1][1] - goal) < 2e-3, 10.0), (
        f"the rail never reached {goal} (at {rail[-1][1]}): the sim stopped serving rail/command"
    )


def wearer_cases() -> list[Case]:
    """The joint-state cases, all counted as ``bad_wearer_targets``; out of range is not
    among them: the sim clips the wearer's finger angles into the joint limits (TEACH: the
    glove pulls the joints there), as the wearer node itself does."""
    lim = default_limits()
    cases = fixed_joint_state_cases(lim.lower, lim.upper, subset_ok=True)
    cases += draw_all(joint_state_cases(lim.lower, lim.upper, subset_ok=True))
    return [Case(c.label, c.msg, "bad_wearer_targets") for c in cases if c.reason != "out_of_range"]


def test_wearer_targets(rig: HandRig) -> None:
    from sensor_msgs.msg import JointState

    pub = matched_publisher(rig.ros, JointState, topics.WEARER_TARGETS, COMMAND_QOS)
    lim = default_limits()
    i = JOINT_INDEX["index_pip"]
    start = float(lim.lower[i] + 0.3 * (lim.upper - lim.lower)[i])
    rig.enter(1)  # TEACH: the glove follows the wearer's targets
    hold = JointState(name=["index_pip"], position=[start])
    wait_reaches(rig, "index_pip", start, lambda: pub.publish(hold))
    rig.ros.spin_for(1.0)  # every joint settles where the glove holds it
    q0 = rig.position().copy()
    cases = wearer_cases()
    t0 = send_and_check_counted(rig, pub, cases)
    assert_held(rig, q0, t0, HELD_DEG)
    TALLY.add("wearer/joint_targets", len(cases))

    goal = float(lim.lower[i] + 0.6 * (lim.upper - lim.lower)[i])
    valid = JointState(name=["index_pip"], position=[goal])
    wait_reaches(rig, "index_pip", goal, lambda: pub.publish(valid))


def test_sim_step_in_realtime(rig: HandRig) -> None:
    """``sim/step`` asks a stepped simulator for control periods; in realtime every request
    is refused (the clock is the wall's): counted as ``step_not_stepped``."""
    from std_msgs.msg import UInt32

    pub = matched_publisher(rig.ros, UInt32, SIM_STEP, COMMAND_QOS)
    values = [0, 1, 500, 2**31, 2**32 - 1, *draw_all(st.integers(0, 2**32 - 1))]
    cases = [Case(f"step_{n}", UInt32(data=n), "step_not_stepped") for n in values]
    t_sim = float(rig.diag.last()["sim_time_s"])
    w0 = time.monotonic()
    send_and_check_counted(rig, pub, cases)
    ahead = float(rig.diag.last()["sim_time_s"]) - t_sim - (time.monotonic() - w0)
    assert ahead < 1.0, f"simulated time ran {ahead:.1f} s ahead of the wall: a step request was run"
    TALLY.add("sim/step", len(cases))


def test_select_task(rig: HandRig) -> None:
    """A task name no task has is refused (``success`` false, saying why) and changes
    nothing; a valid selection right after resets the scene, and ``task_status`` answers."""
    from hiro_interfaces.srv import GetTaskStatus, SelectTask

    select = rig.ros.node.create_client(SelectTask, topics.SELECT_TASK)
    status = rig.ros.node.create_client(GetTaskStatus, topics.TASK_STATUS)
    task = rig.ros.call(status, GetTaskStatus.Request()).task
    names = ["CUP", " cup", "cup\n", "../cup", "cup/../cup", "spec", "hook", "__init__", "x" * 10_000]
    names += draw_all(NAME_TEXT.filter(lambda s: s not in TASKS and s != ""))
    for name in names:
        res = rig.ros.call(select, SelectTask.Request(task=name, seed=7))
        assert not res.success and "unknown task" in res.message, (name, res.message)
    res = rig.ros.call(status, GetTaskStatus.Request())
    assert res.success and res.task == task
    TALLY.add("select_task", len(names))

    other = next(t for t in TASKS if t != task)
    res = rig.ros.call(select, SelectTask.Request(task=other, seed=7))
    assert res.success, res.message
    assert rig.ros.call(status, GetTaskStatus.Request()).task == other
    assert math.isfinite(rig.position().sum()) and rig.proc.running()
