"""``ros2 run hiro_teach replay --ros-args -p bag:=<episode>``: the paper's first method.

Switches the hand to POSITION (``set_mode``), holds the first recorded pose for ``lead_in_s``,
streams the episode's recorded joint positions as ``joint_command`` targets with the original
timing (``rate`` x speed; a sender thread keeps the executor free), listens to the replayed
``joint_states`` and prints the per-joint tracking error (and writes it to ``output`` as YAML).

Parameters: bag (str, required), topic (recorded JointState topic, "joint_states"),
rate (float, 1.0), lead_in_s (float, 1.0), settle_s (float, 0.5), set_mode (bool, true),
wait_s (float, 20: for the driver/simulator to appear), output (str, "" = no file),
diagnostics_rate_hz (float, 1.0).

A replayed ``joint_states`` message that is not a complete, finite pose with every angle in
[-pi, pi] is left out of the tracking error; each is counted by reason in ``/diagnostics``
(``states_rejected``, ``rejected_<reason>``), logged (throttled) and in the final report line.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState

from hiro_interfaces.srv import SetMode
from hiro_msgs_py import node_utils
from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import arrays_to_joint_state, diagnostic_array, joint_state_to_arrays
from hiro_msgs_py.errors import JointNameError, JointValueError
from hiro_msgs_py.node_utils import ServiceCall, ServiceCallError, declare_config, run_node
from hiro_teach import bag_io
from hiro_teach.errors import TeachError
from hiro_teach.replay import schedule_s, tracking_error


@dataclass(frozen=True)
class ReplayConfig:
    bag: str = ""
    topic: str = T.JOINT_STATES
    rate: float = 1.0
    lead_in_s: float = 1.0
    settle_s: float = 0.5
    set_mode: bool = True
    wait_s: float = 20.0
    output: str = ""
    diagnostics_rate_hz: float = 1.0

    def __post_init__(self) -> None:
        if not self.diagnostics_rate_hz > 0:
            raise ValueError(f"diagnostics_rate_hz must be > 0, got {self.diagnostics_rate_hz}")
        if not self.bag:
            raise ValueError("parameter 'bag' (an episode bag directory) is required")
        if not self.rate > 0:
            raise ValueError(f"rate must be > 0, got {self.rate}")
        if self.lead_in_s < 0 or self.settle_s < 0 or self.wait_s <= 0:
            raise ValueError(
                f"lead_in_s/settle_s must be >= 0 and wait_s > 0, got {self.lead_in_s}/{self.settle_s}/{self.wait_s}"
            )
        if self.output and Path(self.output).exists():
            raise ValueError(f"output {self.output!r} exists already, not overwriting")


class ReplayNode(Node):
    def __init__(self) -> None:
        super().__init__("replay")
        self.config = declare_config(self, ReplayConfig, "hiro_teach", "replay.yaml")
        with bag_io.open_episode(self.config.bag) as ep:
            traj = ep.joint_trajectory(self.config.topic)
        if len(traj) < 2:
            raise TeachError(f"{self.config.bag}: fewer than 2 {self.config.topic} messages")
        keep = ~np.isnan(traj.position).any(axis=1)
        self.rec_q = traj.position[keep]
        self.rec_t = schedule_s(traj.log_time_ns[keep], self.config.rate)
        self.pub = node_utils.create_publisher(self, JointState, T.JOINT_COMMAND, Q.COMMAND_QOS)
        node_utils.create_subscription(self, JointState, T.JOINT_STATES, self._on_state, Q.STATE_QOS)
        self.mode_cli = self.create_client(SetMode, T.SET_MODE)
        self.t0: float | None = None  # monotonic time of sample 0's send
        self.rep_t: list[float] = []
        self.rep_q: list[np.ndarray] = []
        self.finished = threading.Event()
        self.error_text = ""
        self.sent = 0
        self.rejected: Counter[str] = Counter()  # replayed joint_states left out, by reason
        self._diag_pub = node_utils.create_publisher(self, DiagnosticArray, T.DIAGNOSTICS, Q.DIAGNOSTICS_QOS)
        self.create_timer(1.0 / self.config.diagnostics_rate_hz, self._publish_diagnostics)
        self.get_logger().info(
            f"replaying {len(self.rec_t)} samples ({self.rec_t[-1]:.2f} s at rate {self.config.rate})"
        )

    def _on_state(self, msg: JointState) -> None:
        q = self._replayed_pose(msg)
        if q is None or self.t0 is None:
            return
        self.rep_t.append(time.monotonic() - self.t0)
        self.rep_q.append(q)

    def _replayed_pose(self, msg: JointState) -> np.ndarray | None:
        """The ``(15,)`` pose of a replayed joint state, or None (counted, logged) if unusable."""
        try:
            q = joint_state_to_arrays(msg).position
        except JointNameError as err:
            reason, text = "bad_names", str(err)
        except JointValueError as err:
            reason, text = "wrong_shape", str(err)
        else:
            if not np.isfinite(q).all():
                reason, text = "non_finite", f"non-finite positions {q.tolist()}"
            elif np.any(np.abs(q) > math.pi):
                reason, text = "out_of_range", f"positions beyond +-pi rad {q.tolist()}"
            else:
                return q
        self.rejected[reason] += 1
        self.get_logger().warning(
            f"{T.JOINT_STATES} left out of the tracking error ({reason}, "
            f"{sum(self.rejected.values())} so far): {text[:300]}",
            throttle_duration_sec=5.0,
        )
        return None

    def _publish_diagnostics(self) -> None:
        refused = sum(self.rejected.values())
        values: dict[str, object] = {
            "samples": len(self.rec_t),
            "samples_sent": self.sent,
            "states_used": len(self.rep_q),
            "states_rejected": refused,
        }
        values.update({f"rejected_{r}": n for r, n in sorted(self.rejected.items())})
        level = DiagnosticStatus.WARN if refused else DiagnosticStatus.OK
        message = f"{refused} joint states rejected" if refused else "replaying"
        stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(diagnostic_array(f"{self.get_name()}: replay", level, message, values, stamp))

    def rejected_line(self) -> str:
        reasons = ", ".join(f"{r} {n}" for r, n in sorted(self.rejected.items())) or "none"
        return f"joint_states rejected: {sum(self.rejected.values())} ({reasons}); used {len(self.rep_q)}"

    def send_all(self) -> None:
        """Sender thread: lead-in hold, then the recorded targets on schedule."""
        first = arrays_to_joint_state(self.rec_q[0])
        end = time.monotonic() + self.config.lead_in_s
        while time.monotonic() < end:
            first.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(first)
            time.sleep(0.02)
        self.t0 = time.monotonic()
        for t, q in zip(self.rec_t, self.rec_q, strict=True):
            delay = self.t0 + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            msg = arrays_to_joint_state(q)
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(msg)
            self.sent += 1
        time.sleep(self.config.settle_s)
        self.finished.set()

    def report(self) -> str:
        err = tracking_error(
            self.rec_t, self.rec_q, np.asarray(self.rep_t), np.asarray(self.rep_q).reshape(-1, self.rec_q.shape[1])
        )
        if self.config.output:
            Path(self.config.output).write_text(
                yaml.safe_dump({"bag": self.config.bag, "rate": self.config.rate, **err.as_dict()})
            )
        return err.table()


def _wait(predicate: Callable[[], bool], timeout: float) -> bool:
    """Poll ``predicate`` (main thread; the executor spins beside it) until true or timeout."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def replay(node: ReplayNode) -> int:
    """The job of ``main``: wait for the hand, switch to POSITION, replay, report; exit code."""
    cfg, log = node.config, node.get_logger()
    if not _wait(lambda: node.count_publishers(T.JOINT_STATES) > 0, cfg.wait_s):
        log.fatal(f"no {T.JOINT_STATES} publisher within {cfg.wait_s} s (start the driver or the simulator)")
        return 1
    if cfg.set_mode:
        if not _wait(node.mode_cli.service_is_ready, cfg.wait_s):
            log.fatal(f"service {T.SET_MODE} not available")
            return 1
        try:  # sent once: a late duplicate would re-hold the hand mid-replay
            res = ServiceCall(
                node.mode_cli,
                SetMode.Request(mode=SetMode.Request.MODE_POSITION),
                timeout_s=cfg.wait_s,
                what=T.SET_MODE,
                idempotent=False,
            ).wait()
        except ServiceCallError as err:
            log.fatal(f"set_mode POSITION failed: {err}")
            return 1
        if not res.success:
            log.fatal(f"set_mode POSITION failed: {res.message}")
            return 1
    sender = threading.Thread(target=node.send_all, daemon=True)
    sender.start()
    limit = node.rec_t[-1] + cfg.lead_in_s + cfg.settle_s + 30
    if not _wait(node.finished.is_set, limit):
        log.fatal(f"the replay did not finish within {limit:.0f} s")
        return 1
    try:
        print(node.report(), flush=True)
        print(node.rejected_line(), flush=True)
    except ValueError as err:
        log.fatal(f"no tracking error: {err}")
        return 1
    return 0


def main(args: list[str] | None = None) -> int:
    return run_node(ReplayNode, args, job=replay)


if __name__ == "__main__":
    raise SystemExit(main())
