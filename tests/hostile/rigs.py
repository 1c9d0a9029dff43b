"""What the hostile-input tests share: a /diagnostics watcher, a publisher that is matched
before it sends, and the driver + emulator rig (installed executables, real pty, real DDS)."""

from __future__ import annotations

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
class DriverRig:
    """``driver`` on the pty of ``mcu_emulator`` (the board model), watched over DDS."""

    ros: Any
    driver: Any
    control: str
    diag: DiagWatch
    states: list[tuple[float, np.ndarray]] = field(default_factory=list)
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
                pytest.fail(f"set_mode({mode}) refused: {res.message}; driver:\n{self.driver.tail(2000)}")
            self.ros.spin_for(0.2)

    def position(self) -> np.ndarray:
        assert self.states, "no joint_states yet"
        return self.states[-1][1]

    def rejected(self) -> dict[str, int]:
        """The driver's ``rejected_<reason>`` counters of its last /diagnostics."""
        return {k[len("rejected_") :]: int(v) for k, v in self.diag.last().items() if k.startswith("rejected_")}


def start_driver_rig(start_exe: Any, ros: Any, tmp_path: Path, driver_params: list[str] = ()) -> DriverRig:  # type: ignore[assignment]
    from sensor_msgs.msg import JointState

    from hiro_interfaces.srv import SetMode
    from hiro_msgs_py.conversions import joint_positions
    from hiro_msgs_py.qos import STATE_QOS, to_rclpy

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
    rig = DriverRig(ros, driver, control, DiagWatch(ros, "board link").attach())
    ros.node.create_subscription(
        JointState,
        topics.JOINT_STATES,
        lambda m: rig.states.append((time.monotonic(), joint_positions(m))),
        to_rclpy(STATE_QOS),
    )
    rig.mode_client = ros.node.create_client(SetMode, topics.SET_MODE)
    if not ros.spin_until(lambda: len(rig.states) > 20 and rig.diag.history, 20.0):
        pytest.fail(f"no joint_states/diagnostics from the driver; output:\n{driver.tail(3000)}")
    return rig
