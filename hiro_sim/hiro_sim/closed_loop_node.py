"""``ros2 run hiro_sim closed_loop``: score checkpoints in the simulator, beside baselines.

Thin ROS glue around :mod:`hiro_bc.closed_loop` (the pure episode specs and tables); the
episodes themselves are ``hiro_sim.closed_loop_runner.SimRunner`` and the baselines
``hiro_sim.closed_loop_baselines``.  It lives with the simulator so that ``hiro_bc`` (what the
real hand needs to run a policy) does not depend on it.  For every label (``policy``, then
each of ``baselines``), task and episode (seeds from ``seed``, the same for every label):

1. ``select_task`` (task, seed) resets the scene: hand open, 100 mm above the object;
2. ``set_mode`` POSITION (TEACH for the wearer baseline);
3. the ``hiro_bc policy`` node for the task's checkpoint (``task_checkpoints`` entry
   ``task=path``, else ``checkpoint``; one process per checkpoint, on simulated time) drives
   the fingers from ``camera/image_raw`` through ``joint_step``, or the baseline commands them;
   the rail follows ``hiro_sim.rail_profile`` (the profile of the wearer's demonstrations);
4. at the end of the profile, ``task_status`` gives the simulator's verdict.

``mode``: ``lockstep`` (default; the sim must run ``time_mode:=lockstep``: it waits at every
camera frame for that frame's answer, so the same checkpoint and seeds give the same
outcomes and step counts whatever the load) or ``realtime`` (the realism check: the sim in
``time_mode:=realtime``, the policy must keep up).  The sim's ``time_mode`` is checked first.

Writes ``output_dir/success.{md,csv,png}`` (per task and label: successes/N, Wilson 95 %
interval, the paper's rate, the mode), ``episodes.csv`` (``hiro_bc.closed_loop.EPISODE_COLUMNS``:
task, seed, label, outcome, steps, missed_frames, mode, ...) and ``policy.log``.  Progress:
``[cup 2/3] policy: success (...)``.  A simulator that stops under an episode (killed) ends
the run: that episode is recorded as ``aborted`` (not a failure, not in N), the tables of
the episodes before it are written, exit code 1.  A malformed ``joint_step`` is not counted
(the simulator refuses it): it is logged (throttled), counted in ``/diagnostics``
(``joint_steps_ignored``, each second) and the total printed at the end.  Exit code 0 when
every episode ran, 1 on bad parameters, no simulator, or a simulator that stopped.  The executor spins in a
background thread; the episodes run in the main thread and only wait on futures and the
clock (``hiro_msgs_py.node_utils.run_node`` with a job).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.srv import GetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, JointState
from std_msgs.msg import Float64, UInt32

from hiro_bc import closed_loop as cl
from hiro_bc.checkpoint import load_model
from hiro_bc.errors import BcError, EpisodeError
from hiro_interfaces.msg import JointStep
from hiro_interfaces.srv import GetTaskStatus, SelectTask, SetMode
from hiro_msgs_py import node_utils, topics
from hiro_msgs_py.conversions import (
    array_to_joint_step,
    arrays_to_joint_state,
    diagnostic_array,
    joint_step_to_array,
    stamp_to_ns,
)
from hiro_msgs_py.errors import HiroError
from hiro_msgs_py.node_utils import ServiceCall, ServiceCallError, declare_config, run_node
from hiro_msgs_py.qos import CAMERA_PUBLISHER_QOS, COMMAND_QOS, DIAGNOSTICS_QOS
from hiro_msgs_py.tasks import BC_TASKS, CAMERA_RATE_HZ
from hiro_msgs_py.validation import require_positive_fields
from hiro_sim.closed_loop_baselines import Baseline, DemoLibrary
from hiro_sim.closed_loop_runner import SimRunner
from hiro_sim.rail_profile import make_rail_profile
from hiro_sim.sim_streams import SIM_STEP


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Parameters of ``closed_loop`` (defaults in ``config/closed_loop.yaml``).

    ``mode``: lockstep | realtime.  ``checkpoint``: the ``train`` checkpoint for every task
    without a ``task_checkpoints`` entry (``"task=path"``: one model per task).  ``tasks``:
    paper tasks.  ``episodes_per_task``: N.  ``seed``: episode seeds (see
    ``closed_loop.episode_specs``).  ``output_dir``: where the tables go.  ``baseline``: run
    ``baselines`` (a subset of never_step, replay, wearer) on the same seeds.
    ``demonstrations``: a folder of recorded demonstration bags (the replay baseline).
    ``threshold``, ``num_threads``: passed to the policy node.  ``command_rate_hz``: rail
    commands per simulated second (realtime).  ``settle_s``: simulated seconds after
    ``select_task`` before a realtime episode starts.  ``service_timeout_s``,
    ``policy_start_timeout_s``, ``episode_timeout_s``: wall-clock limits, s.
    """

    checkpoint: str = ""
    mode: str = "lockstep"
    task_checkpoints: list[str] = field(default_factory=lambda: [""])  # [""]: none (a typed empty list)
    tasks: list[str] = field(default_factory=lambda: list(BC_TASKS))
    episodes_per_task: int = 3
    seed: int = 1001
    output_dir: str = "closed_loop_results"
    baseline: bool = True
    baselines: list[str] = field(default_factory=lambda: [cl.NEVER_STEP])
    demonstrations: str = ""
    threshold: float = 0.5
    num_threads: int = 1
    command_rate_hz: float = 50.0
    settle_s: float = 0.3
    service_timeout_s: float = 10.0
    policy_start_timeout_s: float = 90.0
    episode_timeout_s: float = 300.0

    def __post_init__(self) -> None:
        if self.mode not in cl.MODES:
            raise BcError(f"mode must be one of {cl.MODES}, got {self.mode!r}")
        unknown = [t for t in self.tasks if t not in BC_TASKS]
        if not self.tasks or unknown:
            raise BcError(f"tasks must be a non-empty list of {list(BC_TASKS)}, got {list(self.tasks)}")
        try:
            per_task = cl.parse_task_checkpoints(self.task_checkpoints)
        except ValueError as err:
            raise BcError(str(err)) from None
        bad = [b for b in self.baselines if b not in cl.BASELINES]
        if bad or len(set(self.baselines)) != len(self.baselines):
            raise BcError(f"baselines must be distinct names of {list(cl.BASELINES)}, got {list(self.baselines)}")
        uncovered = [t for t in self.tasks if t not in per_task]
        if uncovered and not self.checkpoint and not self.active_baselines:
            raise BcError("checkpoint is required: -p checkpoint:=RUN/best.pt (or task_checkpoints, or baselines)")
        for path in {*(per_task[t] for t in self.tasks if t in per_task), *([self.checkpoint] * bool(uncovered))}:
            if path and not Path(path).expanduser().is_file():
                raise BcError(f"checkpoint {path!r} is not a file")
            if path:
                load_model(Path(path).expanduser())  # refuse it now, not once the sim is up
        if cl.REPLAY in self.active_baselines and not self.demonstrations:
            raise BcError("the replay baseline needs -p demonstrations:=DIR (recorded demonstration bags)")
        if self.episodes_per_task < 1 or self.seed < 0:
            raise BcError(f"episodes_per_task must be >= 1 and seed >= 0, got {self.episodes_per_task}, {self.seed}")
        if not self.output_dir:
            raise BcError("output_dir must not be empty")
        if not 0.0 < self.threshold < 1.0 or self.num_threads < 1:
            raise BcError(f"threshold must be in (0, 1) and num_threads >= 1, got {self.threshold}, {self.num_threads}")
        require_positive_fields(
            self, ("command_rate_hz", "service_timeout_s", "policy_start_timeout_s", "episode_timeout_s"), BcError
        )
        if not self.settle_s >= 0:
            raise BcError(f"settle_s must be >= 0, got {self.settle_s}")

    @property
    def active_baselines(self) -> list[str]:
        return list(self.baselines) if self.baseline else []

    def policies(self) -> dict[str, str | dict[str, str]]:
        """Label -> policy for ``closed_loop.episode_specs``: the checkpoints per task
        (absolute paths), then the baselines."""
        per_task = cl.parse_task_checkpoints(self.task_checkpoints)
        out: dict[str, str | dict[str, str]] = {}
        if self.checkpoint or per_task:
            paths = {t: per_task.get(t, self.checkpoint) for t in self.tasks}
            out[cl.POLICY_LABEL] = {t: str(Path(p).expanduser().resolve()) for t, p in paths.items()}
        out.update({b: b for b in self.active_baselines})
        return out


DIAGNOSTICS_PERIOD_S = 1.0
"""How often ``/diagnostics`` reports the joint_step counters (wall time: also while the
simulator waits in lockstep), s."""


class ClosedLoopNode(Node):
    """The ROS side of one evaluation: clients, the command publishers, a joint_step counter
    and (lockstep) the baseline's answer to every camera frame."""

    def __init__(self) -> None:
        super().__init__("closed_loop")
        self.config = declare_config(self, ClosedLoopConfig, "hiro_sim", "closed_loop.yaml")
        pub = node_utils.create_publisher
        self.rail_pub = pub(self, Float64, topics.RAIL_COMMAND, COMMAND_QOS)
        self.step_pub = pub(self, UInt32, SIM_STEP, COMMAND_QOS)
        self.command_pubs = {
            topics.JOINT_STEP: pub(self, JointStep, topics.JOINT_STEP, COMMAND_QOS),
            topics.JOINT_COMMAND: pub(self, JointState, topics.JOINT_COMMAND, COMMAND_QOS),
            topics.WEARER_TARGETS: pub(self, JointState, topics.WEARER_TARGETS, COMMAND_QOS),
        }
        node_utils.create_subscription(self, JointStep, topics.JOINT_STEP, self._on_step, COMMAND_QOS)
        node_utils.create_subscription(self, CameraInfo, topics.CAMERA_INFO, self._on_frame, CAMERA_PUBLISHER_QOS)
        self.clients_: dict[str, Any] = {
            "select_task": self.create_client(SelectTask, topics.SELECT_TASK),
            "set_mode": self.create_client(SetMode, topics.SET_MODE),
            "task_status": self.create_client(GetTaskStatus, topics.TASK_STATUS),
            "sim_parameters": self.create_client(GetParameters, "sim/get_parameters"),
        }
        self._lock = threading.Lock()
        self._messages = 0
        self._steps = 0
        self.ignored = 0
        """Malformed ``joint_step`` messages seen (not counted as steps; the simulator refuses them)."""
        self._answer: tuple[Baseline, int] | None = None
        self._diag_pub = pub(self, DiagnosticArray, topics.DIAGNOSTICS, DIAGNOSTICS_QOS)
        self.create_timer(
            DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def _on_step(self, msg: JointStep) -> None:
        try:
            steps = int(np.count_nonzero(joint_step_to_array(msg)))
        except (HiroError, ValueError, TypeError) as err:  # the simulator refuses it too, and counts it
            with self._lock:
                self.ignored += 1
            self.get_logger().warning(f"malformed joint_step not counted: {err}", throttle_duration_sec=5.0)
            return
        with self._lock:
            self._messages += 1
            self._steps += steps

    def _publish_diagnostics(self) -> None:
        with self._lock:
            values = {
                "joint_steps": self._messages,
                "joint_step_flexions": self._steps,
                "joint_steps_ignored": self.ignored,
            }
        self._diag_pub.publish(
            diagnostic_array(
                f"{self.get_name()}: closed-loop evaluation",
                DiagnosticStatus.OK,
                "evaluating",
                values,
                self.get_clock().now().to_msg(),
            )
        )

    def set_answer(self, baseline: Baseline | None, t0_ns: int = 0) -> None:
        """Answer every camera frame with ``baseline``'s command at the frame's episode time
        (``t0_ns``: the episode's start, simulated); None stops answering."""
        with self._lock:
            self._answer = None if baseline is None else (baseline, t0_ns)

    def _on_frame(self, msg: CameraInfo) -> None:
        with self._lock:
            answer = self._answer
        if answer is not None:
            stamp = stamp_to_ns(msg.header.stamp)
            self.send_command(answer[0].command((stamp - answer[1]) * 1e-9), stamp)

    def send_command(self, command: tuple[str, np.ndarray] | None, stamp_ns: int) -> None:
        """Publish a baseline's ``(topic, joint array)`` stamped ``stamp_ns``."""
        if command is None:
            return
        topic, values = command
        msg = array_to_joint_step(values, stamp_ns=stamp_ns) if topic == topics.JOINT_STEP else None
        self.command_pubs[topic].publish(msg or arrays_to_joint_state(values, stamp_ns=stamp_ns))

    def step_counts(self) -> tuple[int, int]:
        """``(joint_step messages, joint steps)`` seen so far."""
        with self._lock:
            return self._messages, self._steps

    def now_s(self) -> float:
        """The node's clock (simulated time), s."""
        return self.get_clock().now().nanoseconds * 1e-9


def wait_for_sim(node: ClosedLoopNode) -> float:
    """The sim's services, its ``time_mode`` checked against ``mode``; returns its control
    rate, Hz.  EvaluationAborted with what is missing or wrong."""
    cfg = node.config
    deadline = time.monotonic() + cfg.service_timeout_s
    missing = list(node.clients_)
    while time.monotonic() < deadline:
        missing = [n for n, c in node.clients_.items() if not c.service_is_ready()]
        if not missing:
            break
        time.sleep(0.05)
    else:
        raise cl.EvaluationAborted(
            f"no simulator: services {missing} not available after {cfg.service_timeout_s:g} s "
            f"(start `ros2 run hiro_sim sim --ros-args -p time_mode:={cfg.mode}` on this ROS_DOMAIN_ID)"
        )
    req = GetParameters.Request()
    req.names = ["time_mode", "control_rate_hz"]
    try:
        values = ServiceCall(node.clients_["sim_parameters"], req, timeout_s=cfg.service_timeout_s).wait().values
    except ServiceCallError as err:
        raise cl.EvaluationAborted(f"the sim's parameters: {err}") from None
    time_mode, rate = values[0].string_value, values[1].double_value
    if time_mode != cfg.mode:
        raise cl.EvaluationAborted(
            f"mode {cfg.mode} needs the sim in time_mode {cfg.mode}, it runs {time_mode!r} "
            f"(start it with -p time_mode:={cfg.mode}, or run closed_loop with -p mode:={time_mode})"
            if time_mode in cl.MODES
            else f"mode {cfg.mode} needs the sim in time_mode {cfg.mode}, it runs {time_mode!r}"
        )
    if cfg.mode == "realtime":  # episode timing follows /clock
        while node.now_s() <= 0:
            if time.monotonic() > deadline + cfg.service_timeout_s:
                raise cl.EvaluationAborted("no /clock from the sim (is use_sim_time true?)")
            time.sleep(0.05)
    return float(rate)


def run(node: ClosedLoopNode) -> int:
    """The evaluation (main thread, while the executor spins): exit code 0 or 1."""
    cfg = node.config
    out_dir = Path(cfg.output_dir).expanduser().resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    policies = cfg.policies()
    specs = cl.episode_specs(
        policies,
        make_rail_profile,
        tasks=cfg.tasks,
        episodes_per_task=cfg.episodes_per_task,
        seed=cfg.seed,
        camera_rate_hz=CAMERA_RATE_HZ,
    )
    print(
        f"[closed_loop] {len(specs)} episodes ({cfg.mode}): {cfg.tasks} x {cfg.episodes_per_task} x "
        f"{list(policies)}; output {out_dir}",
        flush=True,
    )
    try:
        demos = DemoLibrary(Path(cfg.demonstrations).expanduser(), cfg.tasks) if cl.REPLAY in policies else None
    except EpisodeError as err:
        print(f"[closed_loop] replay baseline: {err}", file=sys.stderr, flush=True)
        return 1
    code = 0
    runner: SimRunner | None = None
    try:
        runner = SimRunner(node, out_dir, wait_for_sim(node), demos)
        results = cl.evaluate(specs, runner, mode=cfg.mode)
    except cl.EvaluationStopped as err:
        print(f"[closed_loop] aborted: {err}", file=sys.stderr, flush=True)
        results, code = err.results, 1
    except cl.EvaluationAborted as err:
        print(f"[closed_loop] aborted: {err}", file=sys.stderr, flush=True)
        return 1
    finally:
        if runner is not None:
            runner.stop_policy()
    rows = cl.success_table(results, list(policies))
    paths = cl.write_report(rows, out_dir, stem="success", mode=cfg.mode)
    paths.append(cl.write_episodes(results, out_dir / "episodes.csv"))
    print(cl.to_markdown(rows, cfg.mode), flush=True)
    if node.ignored:
        print(f"[closed_loop] malformed joint_step messages ignored: {node.ignored}", flush=True)
    print(f"[closed_loop] wrote {', '.join(str(p) for p in paths)}", flush=True)
    return code


def main(args: Sequence[str] | None = None) -> int:
    return run_node(ClosedLoopNode, args, job=run)


if __name__ == "__main__":
    sys.exit(main())
