"""What the hostile-input tests share: a /diagnostics watcher, a publisher that is matched
before it sends, the hand rigs (driver + emulator on a real pty, or sim; installed
executables, real DDS) and the checks the hand nodes share."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiro_msgs_py import topics

DIAG_RATE_HZ = 5.0


@dataclass
class DiagWatch:
    """The key/values of every /diagnostics status whose name contains ``name``."""

    ros: Any
    name: str
    history: list[dict[str, str]] = field(default_factory=list)
    levels: list[int] = field(default_factory=list)

    def attach(self) -> DiagWatch:
        from diagnostic_msgs.msg import DiagnosticArray

        from hiro_msgs_py.qos import DIAGNOSTICS_QOS, to_rclpy

        def on_diag(msg: DiagnosticArray) -> None:
            for s in msg.status:
                if self.name in s.name:
                    self.history.append({kv.key: kv.value for kv in s.values})
                    level = s.level
                    self.levels.append(level[0] if isinstance(level, bytes) else int(level))

        self.ros.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, to_rclpy(DIAGNOSTICS_QOS))
        return self

    def last(self) -> dict[str, str]:
        return self.history[-1] if self.history else {}

    def wait(self, pred: Callable[[dict[str, str]], bool], timeout: float = 15.0, what: str = "") -> dict[str, str]:
        """The first report after now that satisfies ``pred``; fails loudly on timeout."""
        n = len(self.history)
        ok = self.ros.spin_until(lambda: any(pred(d) for d in self.history[n:]), timeout)
        if not ok:
            pytest.fail(f"/diagnostics '{self.name}' never showed {what or pred} in {timeout} s; last {self.last()}")
        return next(d for d in self.history[n:] if pred(d))

    def count(self, key: str) -> int:
        return int(self.last().get(key, 0))


def matched_publisher(ros: Any, msg_type: Any, topic: str, qos: Any, timeout: float = 15.0) -> Any:
    """A publisher on ``topic`` that has matched at least one subscription (fails if not)."""
    from hiro_msgs_py.qos import to_rclpy

    pub = ros.node.create_publisher(msg_type, topic, to_rclpy(qos))
    if not ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout):
        pytest.fail(f"no subscription of {topic} matched within {timeout} s")
    return pub


def publish_all(ros: Any, pub: Any, msgs: list[Any], gap_s: float = 0.004) -> None:
    """Publish each message, spinning ``gap_s`` between (the reliable history never overflows)."""
    for msg in msgs:
        pub.publish(msg)
        ros.spin_for(gap_s)


@dataclass
class HandRig:
    """A hand node (``driver`` on the pty of ``mcu_emulator``, the board model, or ``sim``),
    watched over DDS: its joint_states, its /diagnostics status, a ``set_mode`` client."""

    ros: Any
    proc: Any
    diag: DiagWatch
    control: str = ""
    """The emulator's control socket (driver only)."""
    states: list[tuple[float, np.ndarray]] = field(default_factory=list)
    efforts: list[tuple[float, np.ndarray]] = field(default_factory=list)
    mode_client: Any = None

    def emu(self, cmd: str, **kw: Any) -> dict[str, Any]:
        from hiro_driver.emulator import request

        return request(self.control, {"cmd": cmd, **kw})

    def set_mode(self, mode: int) -> Any:
        from hiro_interfaces.srv import SetMode

        return self.ros.call(self.mode_client, SetMode.Request(mode=mode))

    def enter(self, mode: int, timeout: float = 10.0) -> Any:
        """``set_mode`` that must succeed; a refusal for a link that a loaded machine let time
        out for a moment (``no_link``/``no_state``) is retried until ``timeout``."""
        deadline = time.monotonic() + timeout
        while True:
            res = self.set_mode(mode)
            if res.success:
                return res
            if time.monotonic() > deadline or not any(r in res.message for r in ("not connected", "no complete")):
                pytest.fail(f"set_mode({mode}) refused: {res.message}; node:\n{self.proc.tail(2000)}")
            self.ros.spin_for(0.2)

    def position(self) -> np.ndarray:
        assert self.states, "no joint_states yet"
        return self.states[-1][1]

    def rejected(self) -> dict[str, int]:
        """The node's ``rejected_<reason>`` counters of its last /diagnostics."""
        return {k[len("rejected_") :]: int(v) for k, v in self.diag.last().items() if k.startswith("rejected_")}


def watch_hand(ros: Any, proc: Any, diag_name: str, control: str = "", min_states: int = 20) -> HandRig:
    """The rig of a started hand node: waits for ``min_states`` joint_states and /diagnostics."""
    from sensor_msgs.msg import JointState

    from hiro_interfaces.srv import SetMode
    from hiro_msgs_py.conversions import joint_positions
    from hiro_msgs_py.qos import STATE_QOS, to_rclpy

    rig = HandRig(ros, proc, DiagWatch(ros, diag_name).attach(), control)

    def on_state(m: JointState) -> None:
        t = time.monotonic()
        rig.states.append((t, joint_positions(m)))
        if len(m.effort):
            rig.efforts.append((t, np.asarray(m.effort, dtype=float)))

    ros.node.create_subscription(JointState, topics.JOINT_STATES, on_state, to_rclpy(STATE_QOS))
    rig.mode_client = ros.node.create_client(SetMode, topics.SET_MODE)
    if not ros.spin_until(lambda: len(rig.states) >= min_states and rig.diag.history, 30.0):
        pytest.fail(f"no joint_states/diagnostics from {diag_name}; output:\n{proc.tail(3000)}")
    return rig


def start_driver_rig(start_exe: Any, ros: Any, tmp_path: Path, driver_params: list[str] = ()) -> HandRig:  # type: ignore[assignment]
    link, control = str(tmp_path / "mcu"), str(tmp_path / "mcu.sock")
    start_exe(
        "hiro_driver",
        "mcu_emulator",
        ["--link", link, "--control", control, "--seed", "3"],
        ready="mcu_emulator: ready",
    )
    params = ["port:=" + link, f"diagnostics_rate_hz:={DIAG_RATE_HZ}", "link_timeout_s:=1.0", *driver_params]
    driver = start_exe(
        "hiro_driver", "driver", ["--ros-args", *[a for p in params for a in ("-p", p)]], ready="board connected"
    )
    return watch_hand(ros, driver, "board link", control)


def start_sim_rig(start_exe: Any, ros: Any, sim_params: list[str] = (), min_states: int = 20) -> HandRig:  # type: ignore[assignment]
    """``sim`` (default: realtime with the camera off, the hand's interface only), diagnostics
    at 5 Hz; ``sim_params`` override."""
    params = ["camera_rate_hz:=0.0", f"diagnostics_rate_hz:={DIAG_RATE_HZ}", *sim_params]
    sim = start_exe(
        "hiro_sim", "sim", ["--ros-args", *[a for p in params for a in ("-p", p)]], ready="sim ready", timeout=180.0
    )
    return watch_hand(ros, sim, "sim: simulated hand", min_states=min_states)


# --------------------------------------------------------------------------- shared checks


def send_and_check_counted(rig: HandRig, pub: Any, cases: list[Any]) -> float:
    """Publish the cases; assert each was refused under its reason (the ``rejected_<reason>``
    deltas equal the cases') and logged once per reason.  Returns the time the first one left."""
    from collections import Counter

    before = rig.rejected()
    total_before = rig.diag.count("commands_rejected")
    t0 = time.monotonic()
    publish_all(rig.ros, pub, [c.msg for c in cases])
    rig.diag.wait(
        lambda d: int(d["commands_rejected"]) >= total_before + len(cases), what=f"{len(cases)} more rejections"
    )
    rig.ros.spin_for(2.0 / DIAG_RATE_HZ)  # one more report: nothing counted twice or late
    after = rig.rejected()
    delta = {r: after.get(r, 0) - before.get(r, 0) for r in after}
    expected = Counter(c.reason for c in cases)
    assert {r: n for r, n in delta.items() if n} == dict(expected)
    out = rig.proc.output()
    for reason in expected:
        assert out.count(f"command rejected ({reason})") == 1, reason  # throttled: once per reason
    return t0


def assert_held(rig: HandRig, q0: np.ndarray, since: float, held_deg: float) -> None:
    """No joint moved more than ``held_deg`` from ``q0`` since ``since`` (monotonic s)."""
    moved = max(float(np.max(np.abs(q - q0))) for t, q in rig.states if t >= since)
    assert math.degrees(moved) < held_deg, f"the hand moved {math.degrees(moved):.1f} deg under hostile commands"


def wait_reaches(rig: HandRig, joint: str, goal: float, publish: Any, timeout: float = 8.0) -> None:
    from hiro_msgs_py.joints import JOINT_INDEX

    i = JOINT_INDEX[joint]
    deadline = time.monotonic() + timeout
    while abs(rig.position()[i] - goal) > 0.05:
        if time.monotonic() > deadline:
            pytest.fail(f"{joint} never reached {goal} (at {rig.position()[i]:.3f}): the node stopped serving")
        publish()
        rig.ros.spin_for(0.02)


def refuse_bad_modes(rig: HandRig, modes: list[int], current: int) -> None:
    """Every mode of ``modes`` is refused (``unknown mode``, the mode stays ``current``),
    counted under ``rejected_bad_mode`` and logged once per call."""
    before = rig.rejected().get("bad_mode", 0)
    for mode in modes:
        res = rig.set_mode(mode)
        assert not res.success and "unknown mode" in res.message, (mode, res.message)
        assert res.mode == current  # unchanged
    rig.diag.wait(lambda d: int(d.get("rejected_bad_mode", 0)) >= before + len(modes), what="bad_mode counted")
    assert rig.rejected()["bad_mode"] == before + len(modes)
    assert rig.proc.output().count("refused: unknown mode") == len(modes)  # one line per refused call


# --------------------------------------------------------------------------- the command interfaces


def exercise_joint_command(rig: HandRig, held_deg: float, while_held: Callable[[float], None] | None = None) -> int:
    """``joint_command`` in POSITION: every hostile case refused and counted, the hand held
    (``while_held(t0)`` checks more), then a valid target reached.  Returns the cases sent."""
    from sensor_msgs.msg import JointState

    from hiro_driver.limits import default_limits
    from hiro_msgs_py.joints import JOINT_INDEX
    from hiro_msgs_py.qos import COMMAND_QOS

    from .cases import draw_all, fixed_joint_state_cases, joint_state_cases

    rig.enter(2)
    pub = matched_publisher(rig.ros, JointState, topics.JOINT_COMMAND, COMMAND_QOS)
    lim = default_limits()
    cases = fixed_joint_state_cases(lim.lower, lim.upper, subset_ok=True)
    cases += draw_all(joint_state_cases(lim.lower, lim.upper, subset_ok=True))
    rig.ros.spin_for(0.3)
    q0 = rig.position().copy()
    t0 = send_and_check_counted(rig, pub, cases)
    assert_held(rig, q0, t0, held_deg)
    if while_held is not None:
        while_held(t0)

    i = JOINT_INDEX["index_pip"]
    goal = float(lim.lower[i] + 0.5 * (lim.upper - lim.lower)[i])
    valid = JointState(name=["index_pip"], position=[goal])
    wait_reaches(rig, "index_pip", goal, lambda: pub.publish(valid))
    assert rig.proc.running()
    return len(cases)


def exercise_joint_step(rig: HandRig, held_deg: float) -> int:
    """``joint_step`` in POSITION: every hostile case refused and counted, the hand held,
    then 20 valid steps of index_pip raise it 20 deg.  Returns the cases sent."""
    from hiro_driver.limits import default_limits
    from hiro_interfaces.msg import JointStep
    from hiro_msgs_py.joints import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
    from hiro_msgs_py.qos import COMMAND_QOS

    from .cases import all_joint_step_cases, joint_step

    rig.enter(2)
    pub = matched_publisher(rig.ros, JointStep, topics.JOINT_STEP, COMMAND_QOS)
    names = list(JOINT_NAMES)
    cases = all_joint_step_cases()
    rig.ros.spin_for(0.3)
    q0 = rig.position().copy()
    t0 = send_and_check_counted(rig, pub, cases)
    assert_held(rig, q0, t0, held_deg)  # ~80 accepted all-true steps would have raised every joint 80 deg

    i = JOINT_INDEX["index_pip"]
    start = float(rig.position()[i])
    valid = joint_step(names, [n == "index_pip" for n in names])
    publish_all(rig.ros, pub, [valid] * 20, gap_s=0.01)
    goal = min(start + math.radians(20), float(default_limits().upper[i]))
    wait_reaches(rig, "index_pip", goal, lambda: pub.publish(JointStep(name=names, step=[False] * NUM_JOINTS)))
    return len(cases)


def exercise_pwm(
    rig: HandRig,
    no_duty_since: Callable[[float], None],
    duty_since: Callable[[float], None],
    settle: Callable[[], None] | None = None,
) -> int:
    """``pwm_command`` in PWM (``settle()`` once there): every hostile case refused and
    counted, ``no_duty_since(t0)`` (nothing reached the motors), then 30 valid duties of 0.2
    on index_pip reach them (``duty_since(t1)``).  Returns the cases sent."""
    from std_msgs.msg import Float64MultiArray

    from hiro_msgs_py.joints import JOINT_NAMES
    from hiro_msgs_py.qos import COMMAND_QOS

    from .cases import all_pwm_cases, pwm

    rig.enter(3)
    pub = matched_publisher(rig.ros, Float64MultiArray, topics.PWM_COMMAND, COMMAND_QOS)
    if settle is not None:
        settle()
    cases = all_pwm_cases()
    t0 = send_and_check_counted(rig, pub, cases)
    no_duty_since(t0)

    valid = pwm([0.2 if n == "index_pip" else 0.0 for n in JOINT_NAMES])
    t1 = time.monotonic()
    publish_all(rig.ros, pub, [valid] * 30, gap_s=0.01)
    rig.ros.spin_for(0.1)
    duty_since(t1)
    return len(cases)


def exercise_set_mode(rig: HandRig, mode_is: Callable[[str], bool]) -> int:
    """``set_mode`` in POSITION: every unknown mode refused (``refuse_bad_modes``), the node
    still POSITION (``mode_is("POSITION")``), then TEACH granted.  Returns the cases sent."""
    from hiro_interfaces.srv import SetMode

    from .cases import bad_modes

    rig.enter(SetMode.Request.MODE_POSITION)
    modes = bad_modes()
    refuse_bad_modes(rig, modes, SetMode.Request.MODE_POSITION)
    assert mode_is("POSITION")

    res = rig.set_mode(SetMode.Request.MODE_TEACH)
    assert res.success and res.mode == SetMode.Request.MODE_TEACH
    assert rig.ros.spin_until(lambda: mode_is("TEACH"), 5.0)
    return len(modes)
