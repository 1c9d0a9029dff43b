"""``ros2 run hiro_sim wearer``: the virtual wearer demonstrates the paper's tasks to ``sim``.

A ROS client of the ``sim`` node, thin glue around :class:`hiro_sim.wearer.VirtualWearer`.
For every planned episode (``tasks`` x ``episodes_per_task``, seeds from ``seed``):

1. ``select_task`` (hiro_interfaces/SelectTask: task, seed) resets the scene;
2. ``set_mode`` TEACH (hiro_interfaces/SetMode): motors passive, the glove moves the fingers;
3. if ``record``: ``recorder/start_episode`` (task, operator_name) -- the recorder records the
   topics exactly as it does for a person wearing the real hand;
4. waits for a fresh ``task/object_pose`` (PoseStamped, what a human sees) and streams
   ``wearer/joint_targets`` (JointState) and ``rail/command`` (Float64) at ``command_rate_hz``
   of simulated time, closing on contact from ``joint_states``;
5. ``task_status`` (GetTaskStatus) and, if ``record``, ``recorder/stop_episode`` with
   ``success_label = task_success``.

Progress on stdout: ``[cup 2/3] grasping``, ... ``[cup 2/3] success (lift 60.2 mm ...)``.
The node runs on simulated time (``use_sim_time: true`` in ``config/wearer.yaml``), so it
works with the sim at 1x or faster.  Service calls are asynchronous and polled from a
steady-clock timer: the executor is never blocked.  Exit code 0 when every episode ran (whatever the task outcomes),
1 when a service failed or timed out.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hiro_interfaces.srv import GetTaskStatus, SelectTask, SetMode, StartEpisode, StopEpisode
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py import node_utils, topics
from hiro_msgs_py.conversions import arrays_to_joint_state, joint_state_to_arrays
from hiro_msgs_py.errors import HiroError
from hiro_msgs_py.node_utils import ServiceCall, ServiceCallError, declare_config, run_node
from hiro_msgs_py.qos import COMMAND_QOS, STATE_QOS
from hiro_msgs_py.tasks import BC_TASKS
from hiro_msgs_py.validation import require_positive_fields
from hiro_sim.errors import SimConfigError
from hiro_sim.scene_layout import PALM_MOUNT_ROT, SceneLayout
from hiro_sim.tasks import TASKS, task_spec
from hiro_sim.wearer import PlannedEpisode, VirtualWearer, episode_plan, offset_from_world, yaw_of

TEACH = SetMode.Request.MODE_TEACH
IDEMPOTENT = frozenset({"select", "mode", "status"})
GRACE_S = 0.5
"""Wall seconds between all services being discovered and the first call."""


@dataclass(frozen=True)
class WearerNodeConfig:
    """Parameters of the ``wearer`` node (defaults in ``config/wearer.yaml``)."""

    tasks: list[str] = field(default_factory=lambda: list(BC_TASKS))
    episodes_per_task: int = 3
    seed: int = 1
    record: bool = True
    operator_name: str = "virtual_wearer"
    command_rate_hz: float = 50.0
    service_timeout_s: float = 10.0
    episode_timeout_s: float = 120.0
    settle_s: float = 0.3
    loop_rate_hz: float = 200.0

    def __post_init__(self) -> None:
        unknown = [t for t in self.tasks if t not in TASKS]
        if not self.tasks or unknown:
            raise SimConfigError(f"tasks must be a non-empty list of {sorted(TASKS)}, got {list(self.tasks)}")
        if self.episodes_per_task < 1 or self.seed < 0:
            raise SimConfigError(
                f"episodes_per_task must be >= 1 and seed >= 0, got {self.episodes_per_task}, {self.seed}"
            )
        require_positive_fields(
            self, ("command_rate_hz", "service_timeout_s", "episode_timeout_s", "loop_rate_hz"), SimConfigError
        )
        if not self.settle_s >= 0:
            raise SimConfigError(f"settle_s must be >= 0, got {self.settle_s}")


class WearerNode(Node):
    """State machine: select -> teach -> start -> run -> status -> stop, per episode."""

    def __init__(self) -> None:
        super().__init__("wearer")
        self.config = declare_config(self, WearerNodeConfig, "hiro_sim", "wearer.yaml")
        cfg = self.config
        self.plan: list[PlannedEpisode] = episode_plan(cfg.tasks, cfg.episodes_per_task, cfg.seed)
        self.results: list[tuple[PlannedEpisode, bool, str]] = []
        self.failed: str | None = None
        self.done = False
        self._hand = load_hand_model()
        self.target_pub = node_utils.create_publisher(self, JointState, topics.WEARER_TARGETS, COMMAND_QOS)
        self.rail_pub = node_utils.create_publisher(self, Float64, topics.RAIL_COMMAND, COMMAND_QOS)
        node_utils.create_subscription(self, JointState, topics.JOINT_STATES, self._on_joints, STATE_QOS)
        node_utils.create_subscription(self, PoseStamped, topics.TASK_OBJECT_POSE, self._on_pose, STATE_QOS)
        self.clients_: dict[str, Any] = {
            "select": self.create_client(SelectTask, topics.SELECT_TASK),
            "mode": self.create_client(SetMode, topics.SET_MODE),
            "status": self.create_client(GetTaskStatus, topics.TASK_STATUS),
        }
        if cfg.record:
            self.clients_["start"] = self.create_client(StartEpisode, topics.START_EPISODE)
            self.clients_["stop"] = self.create_client(StopEpisode, topics.STOP_EPISODE)
        self._measured: np.ndarray | None = None
        self._measured_ns = 0  # stamp of the last joint_states (simulated time)
        self._pose: tuple[int, np.ndarray, float] | None = None  # stamp ns, xyz, yaw
        self._episode = 0
        self._state = "wait_services"
        self._since = time.monotonic()
        self._pending: ServiceCall | None = None
        self._ready_at: float | None = None
        self._wearer: VirtualWearer | None = None
        self._t0_ns = 0
        self._select_ns = 0
        self._next_cmd_ns = 0
        self._last_phase = ""
        # Steady clock: the state machine must run even while /clock has not started.
        self.create_timer(1.0 / cfg.loop_rate_hz, self._loop, clock=Clock(clock_type=ClockType.STEADY_TIME))
        print(
            f"[wearer] {len(self.plan)} episodes: tasks {cfg.tasks} x {cfg.episodes_per_task}, record={cfg.record}",
            flush=True,
        )

    # ------------------------------------------------------------------ inputs
    def _on_joints(self, msg: JointState) -> None:
        try:
            arrays = joint_state_to_arrays(msg)
            self._measured, self._measured_ns = arrays.position, arrays.stamp_ns
        except HiroError as err:
            self.get_logger().warning(f"ignoring joint_states: {err}", throttle_duration_sec=5.0)

    def _on_pose(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._pose = (stamp, np.array([p.x, p.y, p.z]), yaw_of((q.w, q.x, q.y, q.z)))

    # ------------------------------------------------------------------ helpers
    @property
    def episode(self) -> PlannedEpisode:
        return self.plan[self._episode]

    def _tag(self) -> str:
        e = self.episode
        return f"[{e.task} {e.index}/{e.count}]"

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _goto(self, state: str) -> None:
        # Keeps self._pending: states that call a service move on to wait for its response.
        self._state, self._since = state, time.monotonic()

    def _timed_out(self, limit: float) -> bool:
        return time.monotonic() - self._since > limit

    def _fail(self, why: str) -> None:
        self.failed = f"{self._tag()} {why}"
        print(f"{self.failed}", flush=True)
        self.get_logger().error(self.failed)
        self.done = True

    def _call(self, name: str, request: Any) -> None:
        self._pending = ServiceCall(
            self.clients_[name], request, idempotent=name in IDEMPOTENT, timeout_s=self.config.service_timeout_s
        )

    def _response(self, what: str) -> Any | None:
        """The pending call's response (None while pending); fails on timeout/error.

        Idempotent requests are re-sent while unanswered (``ServiceCall``)."""
        if self._pending is None:
            return None
        self._pending.what = what
        try:
            return self._pending.poll()
        except ServiceCallError as err:
            self._fail(str(err))
            return None

    def _accepted(self, what: str, accepted: Callable[[Any], bool] = lambda res: bool(res.success)) -> Any | None:
        """The pending call's response once it is answered and ``accepted``; None while it
        is pending, and None after failing the run (``_fail``) when it is refused."""
        res = self._response(what)
        if res is None or accepted(res):
            return res
        self._fail(f"{what} refused: {res.message}")
        return None

    # ------------------------------------------------------------------ state machine
    def _loop(self) -> None:  # noqa: C901 - one branch per state, kept flat on purpose
        if self.done:
            return
        cfg = self.config
        state = self._state
        if state == "wait_services":
            missing = [n for n, c in self.clients_.items() if not c.service_is_ready()]
            if not missing:
                self._ready_at = self._ready_at or time.monotonic()
                if time.monotonic() - self._ready_at >= GRACE_S:
                    self._goto("select")
            elif self._timed_out(cfg.service_timeout_s):
                self._fail(f"services not available: {missing}")
        elif state == "select":
            req = SelectTask.Request()
            req.task, req.seed = self.episode.task, self.episode.seed
            self._call("select", req)
            self._goto("selecting")
        elif state == "selecting":
            if self._accepted("select_task") is not None:
                self._select_ns = self._now_ns()
                req = SetMode.Request()
                req.mode = TEACH
                self._call("mode", req)
                self._goto("teaching")
        elif state == "teaching":
            if self._accepted("set_mode TEACH", lambda res: bool(res.success) and res.mode == TEACH) is not None:
                if cfg.record:
                    req = StartEpisode.Request()
                    req.task, req.operator_name = self.episode.task, cfg.operator_name
                    req.notes = f"virtual wearer, seed {self.episode.seed}"
                    self._call("start", req)
                    self._goto("starting")
                else:
                    self._goto("wait_pose")
        elif state == "starting":
            if (res := self._accepted("recorder/start_episode")) is not None:
                print(f"{self._tag()} recording {res.bag_path}", flush=True)
                self._goto("wait_pose")
        elif state == "wait_pose":
            settled = self._now_ns() - self._select_ns >= cfg.settle_s * 1e9
            fresh = self._pose is not None and self._pose[0] >= self._select_ns
            if settled and fresh and self._measured is not None:
                self._begin_episode()
            elif self._timed_out(cfg.service_timeout_s):
                self._fail("no fresh task/object_pose and joint_states from the sim")
        elif state == "running":
            self._run_episode()
        elif state == "status":
            self._call("status", GetTaskStatus.Request())
            self._goto("statusing")
        elif state == "statusing":
            res = self._response("task_status")
            if res is not None:
                ok = bool(res.task_success)
                self.results.append((self.episode, ok, res.detail))
                print(f"{self._tag()} {'success' if ok else 'failure'} ({res.detail})", flush=True)
                if cfg.record:
                    req = StopEpisode.Request()
                    req.success_label = ok
                    req.notes = res.detail
                    self._call("stop", req)
                    self._goto("stopping")
                else:
                    self._next_episode()
        elif state == "stopping" and (res := self._accepted("recorder/stop_episode")) is not None:
            print(
                f"{self._tag()} saved {res.bag_path} ({res.message_count} messages, {res.dropped_count} dropped)",
                flush=True,
            )
            self._next_episode()

    def _begin_episode(self) -> None:
        e = self.episode
        assert self._pose is not None
        layout = SceneLayout.for_task(self._hand, task_spec(e.task))
        _, xyz, yaw = self._pose
        nominal = np.asarray(layout.tracked_pos, dtype=np.float64)
        offset = offset_from_world(e.task, xyz, yaw, nominal, PALM_MOUNT_ROT)
        self._wearer = VirtualWearer(e.task, e.seed, offset, hand=self._hand)
        self._t0_ns = self._now_ns()
        self._next_cmd_ns = self._t0_ns
        self._last_phase = ""
        print(
            f"{self._tag()} seed {e.seed}: object seen at offset "
            f"({offset.reach * 1e3:.1f} reach, {offset.lateral * 1e3:.1f} lateral) mm, yaw "
            f"{math.degrees(offset.yaw):.1f} deg; episode {self._wearer.duration:.1f} s",
            flush=True,
        )
        self._goto("running")

    def _run_episode(self) -> None:
        wearer = self._wearer
        assert wearer is not None
        now = self._now_ns()
        t = (now - self._t0_ns) / 1e9
        if t >= wearer.duration:
            self._goto("status")
            return
        if self._timed_out(self.config.episode_timeout_s):
            self._fail(
                f"episode did not finish within {self.config.episode_timeout_s} s "
                f"(simulated time {t:.1f} of {wearer.duration:.1f} s): is the sim running?"
            )
            return
        if now < self._next_cmd_ns:
            return
        self._next_cmd_ns = now + int(1e9 / self.config.command_rate_hz)
        measured_t = (self._measured_ns - self._t0_ns) / 1e9 if self._measured_ns else None
        cmd = wearer.command(t, self._measured, measured_t)
        self.target_pub.publish(arrays_to_joint_state(cmd.joint_targets, stamp_ns=now))
        self.rail_pub.publish(Float64(data=float(cmd.rail_target)))
        if cmd.phase != self._last_phase:
            self._last_phase = cmd.phase
            print(f"{self._tag()} {cmd.phase} ...", flush=True)

    def _next_episode(self) -> None:
        self._episode += 1
        if self._episode >= len(self.plan):
            self.done = True
            self._summary()
        else:
            self._goto("select")

    def _summary(self) -> None:
        by_task: dict[str, list[bool]] = {}
        for e, ok, _ in self.results:
            by_task.setdefault(e.task, []).append(ok)
        parts = [f"{t} {sum(v)}/{len(v)}" for t, v in by_task.items()]
        print(f"[wearer] done: {', '.join(parts)}", flush=True)


def _until_done(node: WearerNode) -> int:
    """The job of ``main``: wait (main thread) while the executor runs the state machine."""
    while not node.done:
        time.sleep(0.05)
    return 1 if node.failed else 0


def main(args: Sequence[str] | None = None) -> int:
    return run_node(WearerNode, args, job=_until_done)


if __name__ == "__main__":
    sys.exit(main())
