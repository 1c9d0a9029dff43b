"""``ros2 run hiro_sim closed_loop``: score a checkpoint in the simulator, beside a never-step baseline.

Thin ROS glue around :mod:`hiro_bc.closed_loop` (the pure episode specs and tables): this
module is its ``EpisodeRunner`` against a running ``hiro_sim sim`` node.  It lives with the
simulator so that ``hiro_bc`` (what the real hand needs to run a policy) does not depend on it.  For every task and
episode (seeds from ``seed``, the same for the policy and the baseline):

1. ``select_task`` (task, seed) resets the scene: hand open, 100 mm above the object;
2. ``set_mode`` POSITION (targets start at the measured, open pose);
3. the ``hiro_bc policy`` node for ``checkpoint`` (started once, as a separate process, on
   simulated time) drives the fingers from ``camera/image_raw`` through ``joint_step``, while
   this node streams ``rail/command`` from ``hiro_sim.rail_profile`` (the profile the virtual
   wearer's demonstrations follow; the policy only moves the fingers, as on the paper's rig);
4. at the end of the profile, ``task_status`` gives the simulator's verdict.

With ``baseline`` true the same seeds are played again with the policy process stopped (a
policy that never steps).  Writes ``output_dir/success.{md,csv,png}`` (task, policy
successes/N, baseline successes/N, paper rate), ``episodes.csv`` (one row per episode) and
``policy.log``.  Progress: ``[cup 2/3] policy: success (...)``.

Episode timing uses simulated time (``/clock``), so the rail follows the profile whatever the
simulator's speed; but the policy must keep up with the camera, so evaluate with the sim in
``realtime`` mode.  The executor spins in a background thread; the episode loop runs in the
main thread and only waits on futures and the clock, so no callback is ever blocked
(``hiro_msgs_py.node_utils.run_node`` with a job).  ``use_sim_time`` defaults to true in
``config/closed_loop.yaml``.  Exit code 0 when every episode ran, 1 on bad parameters, no
simulator, or a simulator that stopped.
"""

from __future__ import annotations

import csv
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64

from hiro_bc import closed_loop as cl
from hiro_bc.checkpoint import load_model
from hiro_bc.errors import BcError
from hiro_interfaces.msg import JointStep
from hiro_interfaces.srv import GetTaskStatus, SelectTask, SetMode
from hiro_msgs_py import launch, node_utils, topics
from hiro_msgs_py.conversions import joint_step_to_array
from hiro_msgs_py.node_utils import ServiceCall, ServiceCallError, declare_config, run_node
from hiro_msgs_py.qos import COMMAND_QOS
from hiro_msgs_py.tasks import BC_TASKS, CAMERA_RATE_HZ
from hiro_msgs_py.validation import require_positive_fields
from hiro_sim.rail_profile import make_rail_profile

POSITION = SetMode.Request.MODE_POSITION
POLICY_LABEL, BASELINE_LABEL = "policy", "baseline"


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Parameters of ``closed_loop`` (defaults in ``config/closed_loop.yaml``).

    ``checkpoint``: the ``train`` checkpoint to evaluate (required).  ``tasks``: paper tasks.
    ``episodes_per_task``: N.  ``seed``: episode seeds (see ``closed_loop.episode_specs``).
    ``output_dir``: where the tables go.  ``baseline``: also run the never-step baseline.
    ``threshold``, ``num_threads``: passed to the policy node.  ``command_rate_hz``: rail
    commands per simulated second.  ``settle_s``: simulated seconds after ``select_task``
    before the episode starts.  ``service_timeout_s``, ``policy_start_timeout_s``,
    ``episode_timeout_s``: wall-clock limits, s.
    """

    checkpoint: str = ""
    tasks: list[str] = field(default_factory=lambda: list(BC_TASKS))
    episodes_per_task: int = 3
    seed: int = 1001
    output_dir: str = "closed_loop_results"
    baseline: bool = True
    threshold: float = 0.5
    num_threads: int = 1
    command_rate_hz: float = 50.0
    settle_s: float = 0.3
    service_timeout_s: float = 10.0
    policy_start_timeout_s: float = 90.0
    episode_timeout_s: float = 120.0

    def __post_init__(self) -> None:
        if not self.checkpoint:
            raise BcError("checkpoint is required: -p checkpoint:=RUN/best.pt")
        if not Path(self.checkpoint).expanduser().is_file():
            raise BcError(f"checkpoint {self.checkpoint!r} is not a file")
        load_model(Path(self.checkpoint).expanduser())  # refuse it now, not once the sim is up
        unknown = [t for t in self.tasks if t not in BC_TASKS]
        if not self.tasks or unknown:
            raise BcError(f"tasks must be a non-empty list of {list(BC_TASKS)}, got {list(self.tasks)}")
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


class ClosedLoopNode(Node):
    """The ROS side of one evaluation: clients, the rail publisher and a joint_step counter."""

    def __init__(self) -> None:
        super().__init__("closed_loop")
        self.config = declare_config(self, ClosedLoopConfig, "hiro_sim", "closed_loop.yaml")
        self.rail_pub = node_utils.create_publisher(self, Float64, topics.RAIL_COMMAND, COMMAND_QOS)
        node_utils.create_subscription(self, JointStep, topics.JOINT_STEP, self._on_step, COMMAND_QOS)
        self.clients_: dict[str, Any] = {
            "select_task": self.create_client(SelectTask, topics.SELECT_TASK),
            "set_mode": self.create_client(SetMode, topics.SET_MODE),
            "task_status": self.create_client(GetTaskStatus, topics.TASK_STATUS),
        }
        self._lock = threading.Lock()
        self._messages = 0
        self._steps = 0
        self._first_step_s: float | None = None

    def _on_step(self, msg: JointStep) -> None:
        try:
            steps = int(np.count_nonzero(joint_step_to_array(msg)))
        except Exception:  # noqa: BLE001 - a malformed message is the sim's to reject
            return
        with self._lock:
            self._messages += 1
            self._steps += steps
            if steps and self._first_step_s is None:
                self._first_step_s = self.now_s()

    def first_step_since(self, reset: bool = False) -> float | None:
        """Simulated time (s) of the first joint step seen since the last reset."""
        with self._lock:
            value = self._first_step_s
            if reset:
                self._first_step_s = None
            return value

    def step_counts(self) -> tuple[int, int]:
        """``(joint_step messages, joint steps)`` seen so far."""
        with self._lock:
            return self._messages, self._steps

    def now_s(self) -> float:
        """The node's clock (simulated time), s."""
        return self.get_clock().now().nanoseconds * 1e-9


class SimRunner:
    """``closed_loop.EpisodeRunner`` against the ``sim`` node (called from the main thread)."""

    def __init__(self, node: ClosedLoopNode, out_dir: Path) -> None:
        self.node = node
        self.cfg = node.config
        self.out_dir = out_dir
        self.policy: launch.Process | None = None
        self.policy_checkpoint: str | None = None
        self._count: dict[str, int] = {}

    # ------------------------------------------------------------------ plumbing
    def wait_for_sim(self) -> None:
        """Services and /clock of the sim, or EvaluationAborted with what is missing."""
        deadline = time.monotonic() + self.cfg.service_timeout_s
        missing = list(self.node.clients_)
        while time.monotonic() < deadline:
            missing = [n for n, c in self.node.clients_.items() if not c.service_is_ready()]
            if not missing and self.node.now_s() > 0:
                return
            time.sleep(0.05)
        clock = "no /clock" if self.node.now_s() <= 0 else "/clock ok"
        raise cl.EvaluationAborted(
            f"no simulator: services {missing or 'ok'}, {clock} after {self.cfg.service_timeout_s:g} s "
            "(start `ros2 run hiro_sim sim --ros-args -p time_mode:=realtime` on this ROS_DOMAIN_ID)"
        )

    def call(self, name: str, request: Any) -> Any:
        """Call a sim service (re-sent while unanswered); EvaluationAborted on a timeout."""
        try:
            return ServiceCall(
                self.node.clients_[name], request, what=name, timeout_s=self.cfg.service_timeout_s
            ).wait()
        except ServiceCallError as err:
            raise cl.EvaluationAborted(f"{err} (did the simulator stop?)") from None

    def sleep_sim(self, seconds: float, deadline: float) -> None:
        end = self.node.now_s() + seconds
        while self.node.now_s() < end:
            if time.monotonic() > deadline:
                raise cl.EvaluationAborted("simulated time stopped advancing (did the sim stop?)")
            time.sleep(0.005)

    # ------------------------------------------------------------------ the policy process
    def ensure_policy(self, checkpoint: str) -> None:
        """Start ``hiro_bc policy`` for ``checkpoint`` (once), or stop it for NEVER_STEP."""
        if checkpoint == cl.NEVER_STEP:
            self.stop_policy()
            return
        if self.policy is not None and self.policy_checkpoint == checkpoint:
            if not self.policy.running():
                raise cl.EvaluationAborted(
                    f"the policy process exited (code {self.policy.popen.returncode}):\n{self.policy.tail(2000)}"
                )
            return
        self.stop_policy()
        log = self.out_dir / "policy.log"
        print(f"[closed_loop] starting hiro_bc policy for {checkpoint} (log {log})", flush=True)
        try:
            self.policy = launch.start(
                "hiro_bc",
                "policy",
                [
                    "--ros-args",
                    "-p",
                    f"checkpoint:={checkpoint}",
                    "-p",
                    f"threshold:={self.cfg.threshold}",
                    "-p",
                    f"num_threads:={self.cfg.num_threads}",
                    "-p",
                    "use_sim_time:=true",
                ],
                log_path=log,
                ready=r"policy ready",
                timeout=self.cfg.policy_start_timeout_s,
            )
        except launch.LaunchError as err:
            raise cl.EvaluationAborted(f"the policy did not start: {err}") from None
        self.policy_checkpoint = checkpoint
        # Discovery: wait until the policy's joint_step publisher is seen (the sim sees it too).
        deadline = time.monotonic() + self.cfg.service_timeout_s
        while self.node.count_publishers(topics.JOINT_STEP) < 1:
            if time.monotonic() > deadline:
                raise cl.EvaluationAborted(
                    f"the policy's {topics.JOINT_STEP} publisher was not "
                    f"discovered within {self.cfg.service_timeout_s:g} s"
                )
            time.sleep(0.05)
        time.sleep(0.5)

    def stop_policy(self) -> None:
        if self.policy is not None:
            code = self.policy.stop()
            print(f"[closed_loop] stopped the policy (exit code {code})", flush=True)
            self.policy = None
            self.policy_checkpoint = None

    # ------------------------------------------------------------------ one episode
    def __call__(self, spec: cl.EpisodeSpec) -> cl.EpisodeResult:
        cfg = self.cfg
        label = BASELINE_LABEL if spec.policy == cl.NEVER_STEP else POLICY_LABEL
        tag = f"[{spec.task} {spec.episode + 1}/{cfg.episodes_per_task}] {label}"
        self.ensure_policy(spec.policy)
        wall_start = time.monotonic()
        deadline = wall_start + cfg.episode_timeout_s
        req = SelectTask.Request()
        req.task, req.seed = spec.task, spec.seed
        res = self.call("select_task", req)
        if not res.success:
            raise BcError(f"select_task refused: {res.message}")
        mode = SetMode.Request()
        mode.mode = POSITION
        res = self.call("set_mode", mode)
        if not res.success or res.mode != POSITION:
            raise BcError(f"set_mode POSITION refused: {res.message}")
        self.node.rail_pub.publish(Float64(data=float(spec.rail.start_height)))
        self.sleep_sim(cfg.settle_s, deadline)
        messages0, steps0 = self.node.step_counts()
        t0 = self.node.now_s()
        self.node.first_step_since(reset=True)
        period = 1.0 / cfg.command_rate_hz
        next_cmd = t0
        while (t := self.node.now_s() - t0) < spec.duration_s:
            if time.monotonic() > deadline:
                raise cl.EvaluationAborted(
                    f"{tag}: episode not done after {cfg.episode_timeout_s:g} s wall "
                    f"(simulated {t:.1f} of {spec.duration_s:.1f} s): is the sim running?"
                )
            if self.policy is not None and not self.policy.running():
                raise cl.EvaluationAborted(f"the policy process exited during {tag}:\n{self.policy.tail(2000)}")
            if t0 + t >= next_cmd:
                next_cmd += period
                self.node.rail_pub.publish(Float64(data=float(spec.rail.target(t))))
            time.sleep(0.002)
        status = self.call("task_status", GetTaskStatus.Request())
        messages1, steps1 = self.node.step_counts()
        messages, steps = messages1 - messages0, steps1 - steps0
        success = bool(status.task_success)
        note = f"{status.detail}; {steps} joint steps in {messages} joint_step messages"
        first = self.node.first_step_since()
        if first is not None and hasattr(spec.rail, "phase_start"):
            note += (
                f", first at t = {first - t0:.1f} s (rail reaches the grasp height at "
                f"{spec.rail.phase_start('dwell'):.1f} s)"
            )
        print(f"{tag}: {'success' if success else 'failure'} ({note})", flush=True)
        return cl.EpisodeResult(
            spec, success, duration_s=time.monotonic() - wall_start, steps_published=steps, note=note
        )


def write_episodes(results: Sequence[cl.EpisodeResult], labels: dict[str, str], path: Path) -> Path:
    """One row per episode: label, task, episode, seed, success, wall seconds, steps, note."""
    by_policy = {p: label for label, p in labels.items()}
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["label", "task", "episode", "seed", "success", "wall_s", "joint_steps", "note"])
        for r in results:
            w.writerow(
                [
                    by_policy.get(r.spec.policy, r.spec.policy),
                    r.spec.task,
                    r.spec.episode,
                    r.spec.seed,
                    int(r.success),
                    round(r.duration_s, 2),
                    r.steps_published,
                    r.note,
                ]
            )
    return path


def run(node: ClosedLoopNode) -> int:
    """The evaluation (main thread, while the executor spins): exit code 0 or 1."""
    cfg = node.config
    out_dir = Path(cfg.output_dir).expanduser().resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    checkpoint = str(Path(cfg.checkpoint).expanduser().resolve())
    labels = {POLICY_LABEL: checkpoint}
    if cfg.baseline:
        labels[BASELINE_LABEL] = cl.NEVER_STEP
    specs = cl.episode_specs(
        labels,
        make_rail_profile,
        tasks=cfg.tasks,
        episodes_per_task=cfg.episodes_per_task,
        seed=cfg.seed,
        camera_rate_hz=CAMERA_RATE_HZ,
    )
    runner = SimRunner(node, out_dir)
    print(
        f"[closed_loop] {len(specs)} episodes: {cfg.tasks} x {cfg.episodes_per_task} x "
        f"{list(labels)}; output {out_dir}",
        flush=True,
    )
    try:
        runner.wait_for_sim()
        results = cl.evaluate(specs, runner)
    except cl.EvaluationAborted as err:
        print(f"[closed_loop] aborted: {err}", file=sys.stderr, flush=True)
        return 1
    finally:
        runner.stop_policy()
    rows = cl.success_table(results, labels)
    paths = cl.write_report(rows, out_dir, stem="success")
    paths.append(write_episodes(results, labels, out_dir / "episodes.csv"))
    print(cl.to_markdown(rows), flush=True)
    print(f"[closed_loop] wrote {', '.join(str(p) for p in paths)}", flush=True)
    return 0


def main(args: Sequence[str] | None = None) -> int:
    return run_node(ClosedLoopNode, args, job=run)


if __name__ == "__main__":
    sys.exit(main())
