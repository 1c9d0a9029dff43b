"""``closed_loop``'s episodes against the ``sim`` node: ``hiro_bc.closed_loop.EpisodeRunner``
over ROS, in lockstep or realtime (ROS glue; the node is ``hiro_sim.closed_loop_node``).

Lockstep (the sim runs ``time_mode: lockstep``, ``hiro_sim.lockstep``): ``select_task`` resets
the scene and the sim holds still; ``set_mode``; then one ``sim/step`` of the whole episode
(its rail profile's duration, in control ticks).  The sim plays the rail profile itself and
waits at every camera frame for the answer stamped with the frame's stamp: the ``hiro_bc
policy`` process's ``joint_step``, or this node's baseline command (``closed_loop_baselines``,
sent from the ``camera/camera_info`` callback with the frame's stamp).  The episode is done
when ``task_status`` reports no pending tick; its counters (joint steps applied, frames missed)
are the simulator's.

Realtime: as the sim's wall clock runs, this node streams ``rail/command`` at
``command_rate_hz`` (simulated) and the baseline's commands; the policy must keep up.

A simulator that stops answering (killed) aborts the episode (``EvaluationAborted``: recorded
as aborted, not as a failure) after ``service_timeout_s``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from std_msgs.msg import Float64, UInt32

from hiro_bc import closed_loop as cl
from hiro_bc.errors import BcError
from hiro_interfaces.srv import GetTaskStatus, SelectTask, SetMode
from hiro_msgs_py import launch, topics
from hiro_msgs_py.node_utils import ServiceCall, ServiceCallError
from hiro_sim.closed_loop_baselines import POSITION, DemoLibrary, make_baseline
from hiro_sim.lockstep import EpisodeCounters, parse_status

POLL_S = 0.2
"""How often (wall) a lockstep episode asks ``task_status`` whether it is done."""


class SimRunner:
    """``closed_loop.EpisodeRunner`` against the ``sim`` node (called from the main thread).

    ``node``: a ``closed_loop_node.ClosedLoopNode``; ``control_rate_hz``: the sim's (lockstep
    episodes are sent as that many ticks per simulated second)."""

    def __init__(self, node: Any, out_dir: Path, control_rate_hz: float, demos: DemoLibrary | None) -> None:
        self.node = node
        self.cfg = node.config
        self.out_dir = out_dir
        self.control_rate_hz = control_rate_hz
        self.demos = demos
        self.policy: launch.Process | None = None
        self.policy_checkpoint: str | None = None

    # ------------------------------------------------------------------ plumbing
    def call(self, name: str, request: Any, idempotent: bool = True) -> Any:
        """Call a sim service; EvaluationAborted when it does not answer (the sim stopped)."""
        try:
            return ServiceCall(
                self.node.clients_[name],
                request,
                what=name,
                timeout_s=self.cfg.service_timeout_s,
                idempotent=idempotent,
            ).wait()
        except ServiceCallError as err:
            raise cl.EvaluationAborted(f"{err} (did the simulator stop?)") from None

    def status(self) -> tuple[Any, EpisodeCounters | None]:
        res = self.call("task_status", GetTaskStatus.Request())
        return res, parse_status(res.message)

    # ------------------------------------------------------------------ the policy process
    def ensure_policy(self, policy: str) -> None:
        """Start ``hiro_bc policy`` for checkpoint ``policy`` (once), or stop it for a baseline."""
        if policy in cl.BASELINES:
            self.stop_policy()
            return
        if self.policy is not None and self.policy_checkpoint == policy:
            self.check_policy("")
            return
        self.stop_policy()
        log = self.out_dir / "policy.log"
        print(f"[closed_loop] starting hiro_bc policy for {policy} (log {log})", flush=True)
        cfg = self.cfg
        args = ["--ros-args", "-p", f"checkpoint:={policy}", "-p", f"threshold:={cfg.threshold}"]
        args += ["-p", f"num_threads:={cfg.num_threads}", "-p", "use_sim_time:=true"]
        try:
            self.policy = launch.start(
                "hiro_bc", "policy", args, log_path=log, ready=r"policy ready", timeout=cfg.policy_start_timeout_s
            )
        except launch.LaunchError as err:
            raise cl.EvaluationAborted(f"the policy did not start: {err}") from None
        self.policy_checkpoint = policy
        # Discovery: the policy's joint_step publisher and its camera subscription seen (the
        # sim, in the same domain, discovers them at about the same time), then a margin.
        deadline = time.monotonic() + cfg.service_timeout_s
        while not self._policy_discovered():
            if time.monotonic() > deadline:
                raise cl.EvaluationAborted(
                    f"the policy's {topics.JOINT_STEP} publisher and {topics.CAMERA_IMAGE} subscription were "
                    f"not discovered within {cfg.service_timeout_s:g} s"
                )
            time.sleep(0.05)
        time.sleep(0.5)

    def _policy_discovered(self) -> bool:
        subscribers = self.node.get_subscriptions_info_by_topic(topics.CAMERA_IMAGE)
        return self.node.count_publishers(topics.JOINT_STEP) >= 1 and any(
            info.node_name == "policy" for info in subscribers
        )

    def check_policy(self, tag: str) -> None:
        if self.policy is not None and not self.policy.running():
            where = f" during {tag}" if tag else ""
            raise cl.EvaluationAborted(
                f"the policy process exited{where} (code {self.policy.popen.returncode}):\n{self.policy.tail(2000)}"
            )

    def stop_policy(self) -> None:
        if self.policy is not None:
            code = self.policy.stop()
            print(f"[closed_loop] stopped the policy (exit code {code})", flush=True)
            self.policy = None
            self.policy_checkpoint = None

    # ------------------------------------------------------------------ one episode
    def __call__(self, spec: cl.EpisodeSpec) -> cl.EpisodeResult:
        cfg = self.cfg
        tag = f"[{spec.task} {spec.episode + 1}/{cfg.episodes_per_task}] {spec.label}"
        self.ensure_policy(spec.policy)
        baseline = None
        if spec.policy in cl.BASELINES:
            baseline = make_baseline(spec.policy, spec.task, spec.seed, spec.rail, self.demos)  # type: ignore[arg-type]
        wall_start = time.monotonic()
        req = SelectTask.Request()
        req.task, req.seed = spec.task, spec.seed
        res = self.call("select_task", req, idempotent=False)
        if not res.success:
            raise BcError(f"select_task refused: {res.message}")
        mode = SetMode.Request()
        mode.mode = baseline.mode if baseline is not None else POSITION
        res = self.call("set_mode", mode, idempotent=False)
        if not res.success or res.mode != mode.mode:
            raise BcError(f"set_mode {mode.mode} refused: {res.message}")
        try:
            if cfg.mode == "lockstep":
                status, counters = self._lockstep(spec, baseline, tag, wall_start)
            else:
                status, counters = self._realtime(spec, baseline, tag, wall_start)
        finally:
            self.node.set_answer(None)
        success = bool(status.task_success)
        if cfg.mode == "lockstep":
            note = f"{status.detail}; {counters.steps} joint steps, {counters.frames} frames, {counters.missed} missed"
        else:  # realtime: frames are not counted, the policy's answers are
            note = f"{status.detail}; {counters.steps} joint steps in {counters.frames} joint_step messages"
        print(f"{tag}: {'success' if success else 'failure'} ({note})", flush=True)
        return cl.EpisodeResult(
            spec,
            success,
            duration_s=time.monotonic() - wall_start,
            steps_published=counters.steps,
            note=note,
            missed_frames=counters.missed,
            mode=cfg.mode,
        )

    def _lockstep(
        self, spec: cl.EpisodeSpec, baseline: Any, tag: str, wall_start: float
    ) -> tuple[Any, EpisodeCounters]:
        _, counters = self.status()
        if counters is None:
            raise cl.EvaluationAborted("mode lockstep needs the sim in time_mode lockstep (its task_status says not)")
        if baseline is not None:
            self.node.set_answer(baseline, counters.t0_ns)
        ticks = int(math.ceil(spec.duration_s * self.control_rate_hz - 1e-6))
        self.node.step_pub.publish(UInt32(data=ticks))
        deadline = wall_start + self.cfg.episode_timeout_s
        while True:
            time.sleep(POLL_S)
            self.check_policy(tag)
            status, counters = self.status()
            if counters is None:
                raise cl.EvaluationAborted("the sim left lockstep mode")
            if counters.frames > 0 and counters.pending == 0:
                return status, counters
            if time.monotonic() > deadline:
                raise cl.EvaluationAborted(
                    f"{tag}: episode not done after {self.cfg.episode_timeout_s:g} s wall "
                    f"({counters.frames} frames, {counters.pending} ticks pending)"
                )

    def _realtime(
        self, spec: cl.EpisodeSpec, baseline: Any, tag: str, wall_start: float
    ) -> tuple[Any, EpisodeCounters]:
        node, cfg = self.node, self.cfg
        node.rail_pub.publish(Float64(data=float(spec.rail.start_height)))
        self._sleep_sim(cfg.settle_s)
        messages0, steps0 = node.step_counts()
        t0 = node.now_s()
        period = 1.0 / cfg.command_rate_hz
        next_cmd = t0
        deadline = wall_start + cfg.episode_timeout_s
        last_t, last_wall = -1.0, time.monotonic()
        while (t := node.now_s() - t0) < spec.duration_s:
            now = time.monotonic()
            if t > last_t:
                last_t, last_wall = t, now
            elif now - last_wall > cfg.service_timeout_s:
                raise cl.EvaluationAborted(f"{tag}: simulated time stopped at {t:.2f} s (did the simulator stop?)")
            if now > deadline:
                raise cl.EvaluationAborted(f"{tag}: episode not done after {cfg.episode_timeout_s:g} s wall")
            self.check_policy(tag)
            if t0 + t >= next_cmd:
                next_cmd += period
                node.rail_pub.publish(Float64(data=float(spec.rail.target(t))))
                if baseline is not None and spec.policy != cl.NEVER_STEP:  # never_step sends nothing
                    node.send_command(baseline.command(t), int(node.now_s() * 1e9))
            time.sleep(0.002)
        status = self.call("task_status", GetTaskStatus.Request())
        messages1, steps1 = node.step_counts()
        return status, EpisodeCounters(steps=steps1 - steps0, frames=messages1 - messages0)

    def _sleep_sim(self, seconds: float) -> None:
        end, deadline = self.node.now_s() + seconds, time.monotonic() + self.cfg.service_timeout_s
        while self.node.now_s() < end:
            if time.monotonic() > deadline:
                raise cl.EvaluationAborted("simulated time stopped advancing (did the sim stop?)")
            time.sleep(0.005)
