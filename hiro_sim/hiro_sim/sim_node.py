"""``sim``: the HIRO Hand in MuJoCo behind exactly the driver's ROS interface.

Driver interface (names and QoS from hiro_msgs_py, the same controller code as ``driver``):
publishes ``joint_states`` and ``/diagnostics``; subscribes ``joint_command``, ``joint_step``,
``pwm_command``; serves ``set_mode``.  Simulator extras: ``camera/image_raw`` (rgb8) and
``camera/camera_info``, ``rail/command`` (std_msgs/Float64, m) and ``rail/state``,
``/clock`` (simulated time), ``select_task`` and ``task_status`` services,
``task/object_pose`` (world frame), ``wearer/joint_targets`` (TEACH), and ``sim/step``
(std_msgs/UInt32: advance N control periods, ``time_mode: stepped`` or ``lockstep``: every
camera frame then waits for its answer, ``hiro_sim.lockstep``).

Every message stamp is simulated time.  One thread, the stepping thread, owns the simulation:
it steps the physics in compiled batches and decides what is published when (a publish
thread fills and sends the messages, ``hiro_sim.stepping.PublishQueue``).  The ROS callbacks run on
the executor (the main thread) and only hand their work to it (``hiro_sim.stepping.Inbox``):
commands are applied between two control ticks, services answer once the stepping thread has
run them.  So the physics is never touched concurrently, and in ``fast`` mode the executor
costs nothing while no message arrives.
"""

from __future__ import annotations

import array
import functools
import math
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64, Float64MultiArray, UInt32

from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.command_handlers import AtClock, CommandHandlers
from hiro_driver.driver_config import installed_controller_defaults
from hiro_driver.mode_service import answer_set_mode
from hiro_interfaces.msg import JointStep
from hiro_interfaces.srv import GetTaskStatus, SelectTask, SetMode
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import (
    array_to_image,
    arrays_to_joint_state,
    diagnostic_array,
    joint_state_to_arrays,
    ns_to_stamp,
    stamp_to_ns,
)
from hiro_msgs_py.errors import JointNameError, JointValueError
from hiro_msgs_py.joints import NUM_JOINTS
from hiro_msgs_py.node_utils import create_publisher, create_subscription, declare_config, run_node
from hiro_msgs_py.qos import CAMERA_PUBLISHER_QOS, COMMAND_QOS, DIAGNOSTICS_QOS, STATE_QOS
from hiro_sim.camera import CameraThread
from hiro_sim.camera_info import camera_info
from hiro_sim.errors import SimError
from hiro_sim.hand_mjcf import CAMERA_FOVY_DEG
from hiro_sim.kernels import read_snapshot
from hiro_sim.lockstep import Lockstep, format_status
from hiro_sim.sim_config import SimConfig
from hiro_sim.sim_diagnostics import sim_diagnostics
from hiro_sim.sim_runner import BATCH_MAX_TICKS, HandSimRunner
from hiro_sim.sim_streams import (
    FAST_PUBLISH_POLL_S,
    SIM_STEP,
    STOP_POLL_S,
    STREAM_BIT_AUX,
    STREAM_BIT_CLOCK,
    STREAM_BIT_STATE,
    STREAMS,
)
from hiro_sim.simulation import Simulation
from hiro_sim.stepping import Inbox, PublishQueue


class SimNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        """``node_kwargs``: rclpy ``Node`` arguments (``context``, ``parameter_overrides``)."""
        super().__init__("sim", **node_kwargs)
        cfg = declare_config(self, SimConfig, "hiro_sim", "sim.yaml", extra_defaults=installed_controller_defaults())
        self.config = cfg
        seed = cfg.seed
        self.sim = Simulation(cfg.task, seed, rail_max_speed=cfg.rail_max_speed_mps)
        cal = Calibration.load(cfg.calibration_file or str(default_calibration_path()))
        self.runner = HandSimRunner(
            self.sim,
            cfg.controller_config(),
            control_rate_hz=cfg.control_rate_hz,
            calibration=cal,
            noise_counts=cfg.sensor_noise_counts,
            seed=seed,
        )
        self._inbox = Inbox(self.runner.interrupt)
        self._out = PublishQueue(
            self._on_publish_error, poll_s=FAST_PUBLISH_POLL_S if cfg.time_mode == "fast" else None
        )
        self._rng = np.random.default_rng()
        self._logged: set[str] = set()
        self._pending_ticks = 0
        self._lockstep = Lockstep(cfg.lockstep_timeout_s) if cfg.time_mode == "lockstep" else None
        self._wall_start = time.monotonic()
        self._sim_start = self.sim.time
        self._published = 0
        self._frames = self._frames_captured = self._last_frame_stamp = 0
        self._render_s: list[float] = []
        self._camera_info = camera_info(*self.sim.camera_size, CAMERA_FOVY_DEG)
        # Messages published at fixed rates are built once and refilled in place (names,
        # frames); the numeric fields are assigned as array.array, rclpy's fast path.
        zeros = np.zeros(NUM_JOINTS)
        self._state_msg = arrays_to_joint_state(zeros, zeros, zeros, frame_id=cfg.frame_id)
        self._rail_msg = JointState()
        self._rail_msg.name = [topics.RAIL_JOINT_NAME]
        self._pose_msg = PoseStamped()
        self._pose_msg.header.frame_id = topics.WORLD_FRAME
        self._clock_msg = Clock()
        self._pub_period = 1.0 / cfg.publish_rate_hz
        self._aux_period = 1.0 / cfg.aux_rate_hz
        self._cam_period = 1.0 / cfg.camera_rate_hz if cfg.camera_rate_hz > 0 else math.inf
        self._clock_period = 1.0 / cfg.clock_rate_hz
        self._fast_batch_ticks = max(
            1, min(BATCH_MAX_TICKS, int(round(cfg.fast_batch_max_s / self.runner.control_period)))
        )
        self._restart_schedule()
        # The camera renders on its own thread (overlapped with stepping) unless disabled.
        self._camera_thread = CameraThread(self.sim) if cfg.camera_thread and cfg.camera_rate_hz > 0 else None

        # Commands reach the controller on the stepping thread, at simulated time.
        self._commands = CommandHandlers(
            AtClock(self.runner.controller, lambda: self.sim.time), self.runner.controller.rejected, self.get_logger()
        )
        pub, posted, called = functools.partial(create_publisher, self), self._posted, self._called
        sub = functools.partial(create_subscription, self)
        self.state_pub = pub(JointState, topics.JOINT_STATES, STATE_QOS)
        self.diag_pub = pub(DiagnosticArray, topics.DIAGNOSTICS, DIAGNOSTICS_QOS)
        self.image_pub = pub(Image, topics.CAMERA_IMAGE, CAMERA_PUBLISHER_QOS)
        self.info_pub = pub(CameraInfo, topics.CAMERA_INFO, CAMERA_PUBLISHER_QOS)
        self.rail_pub = pub(JointState, topics.RAIL_STATE, STATE_QOS)
        self.pose_pub = pub(PoseStamped, topics.TASK_OBJECT_POSE, STATE_QOS)
        self.clock_pub = pub(Clock, topics.CLOCK, QoSProfile(depth=10))
        sub(JointState, topics.JOINT_COMMAND, posted(self._commands.on_joint_command, True), COMMAND_QOS)
        sub(JointStep, topics.JOINT_STEP, posted(self._commands.on_joint_step, True), COMMAND_QOS)
        sub(Float64MultiArray, topics.PWM_COMMAND, posted(self._commands.on_pwm), COMMAND_QOS)
        sub(Float64, topics.RAIL_COMMAND, posted(self._on_rail), COMMAND_QOS)
        sub(JointState, topics.WEARER_TARGETS, posted(self._on_wearer, True), COMMAND_QOS)
        sub(UInt32, SIM_STEP, posted(self._on_step_request), COMMAND_QOS)
        self.create_service(SetMode, topics.SET_MODE, called(self._on_set_mode))
        self.create_service(SelectTask, topics.SELECT_TASK, called(self._on_select_task))
        self.create_service(GetTaskStatus, topics.TASK_STATUS, called(self._on_task_status))
        self.create_timer(1.0 / cfg.diagnostics_rate_hz, lambda: self._inbox.post(self._publish_diagnostics))
        # The stepping thread's failure is raised on the executor (out of spin, as a callback's
        # error would be): the node stops with the error instead of hanging.
        self._failure: BaseException | None = None
        self._failure_signal = self.create_guard_condition(self._raise_failure)
        self._publish_clock()
        self._out.wake()
        self._stepper = threading.Thread(target=self._run, name="hiro_sim-step", daemon=True)
        self._stepper.start()
        self.get_logger().info(
            f"sim ready: task {cfg.task} (seed {seed}), {cfg.time_mode} time, control "
            f"{cfg.control_rate_hz:g} Hz ({self.runner.steps_per_tick} x {self.sim.timestep:g} s "
            f"physics), camera {cfg.camera_rate_hz:g} Hz; DISARMED"
        )

    # ------------------------------------------------------------ executor -> stepping thread
    def _posted(self, handler: Callable[[Any], bool | None], answer: bool = False) -> Callable[[Any], None]:
        """A callback handing ``handler(msg)`` to the stepping thread (a lockstep ``answer``:
        through ``Lockstep.answer``; such a handler returns False for a malformed ``msg``)."""
        post, ls = self._inbox.post, self._lockstep
        if answer and ls is not None:
            stamped = functools.partial(ls.answer, handler)
            return lambda msg: (post(functools.partial(stamped, msg, stamp_to_ns(msg.header.stamp))), None)[1]
        return lambda msg: (post(lambda: handler(msg)), None)[1]

    def _called(self, handler: Callable[[Any, Any], Any]) -> Callable[[Any, Any], Any]:
        """A service callback that runs ``handler(request, response)`` on the stepping thread
        and answers with its result."""
        call = self._inbox.call
        return lambda request, response: call(lambda: handler(request, response))

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise self._failure

    # ------------------------------------------------------------------ stepping
    def _run(self) -> None:
        """The stepping thread: jobs from the callbacks, then physics, until shutdown."""
        step = getattr(self, f"_step_{self.config.time_mode}")  # one per SimConfig TIME_MODES
        inbox = self._inbox
        try:
            while not inbox.closed:
                inbox.run_pending()
                step()
        except BaseException as err:
            self.get_logger().fatal(f"simulation stopped: {type(err).__name__}: {err}")
            self._failure = err
            inbox.close(err)
            self._failure_signal.trigger()

    def _step_fast(self) -> None:
        """As fast as the CPU allows: one batch (up to ``fast_batch_max_s``, the next camera
        frame or a job)."""
        self._ticks(self._fast_batch_ticks)
        if self._camera_thread is not None:
            self._publish_frames(wait=False)  # what is ready; rendering overlaps stepping

    def _step_realtime(self) -> None:
        """Catch up with the wall clock (times ``real_time_factor``), then sleep until the
        next control tick is due or a job arrives."""
        cfg, period = self.config, self.runner.control_period
        target = self._sim_start + (time.monotonic() - self._wall_start) * cfg.real_time_factor
        if target - self.sim.time > 0.25:  # fell far behind (CPU starved): resync, no spiral
            self._wall_start, self._sim_start = time.monotonic(), self.sim.time
            target = self.sim.time + period
        half = 0.5 * period
        flag = self.runner.interrupt
        while self.sim.time + half < target and flag[0] == 0:
            self._ticks(BATCH_MAX_TICKS, target, half)
        if self._camera_thread is not None:
            self._publish_frames(wait=True)  # every frame of this catch-up, now
        due = self._wall_start + (self.sim.time + half - self._sim_start) / cfg.real_time_factor
        self._inbox.wait(max(0.0, due - time.monotonic()))

    def _step_stepped(self) -> None:
        """Only what ``sim/step`` asked for; otherwise sleep until a job arrives."""
        flag = self.runner.interrupt
        while self._pending_ticks > 0 and flag[0] == 0:
            self._pending_ticks -= self._ticks(self._pending_ticks)
        if self._pending_ticks == 0:
            if self._camera_thread is not None:
                self._publish_frames(wait=True)  # the frames of these steps, before waiting
            self._inbox.wait(STOP_POLL_S)

    def _step_lockstep(self) -> None:
        """As ``stepped``, the rail following the episode's profile, and after every camera
        frame a wait for its answer (``FrameGate``)."""
        assert self._lockstep is not None
        flag, lockstep, rail = self.runner.interrupt, self._lockstep, self._lockstep.rail
        warn = self.get_logger().warning
        while self._pending_ticks > 0 and flag[0] == 0:
            frames = self._frames_captured
            self._pending_ticks -= self._ticks(self._pending_ticks, rail.next_time if rail else math.inf, 1e-9)
            if rail is not None and (target := rail.due(self.sim.time)) is not None:
                self.sim.set_rail_target(target)
            if self._frames_captured != frames:
                if self._camera_thread is not None:
                    self._publish_frames(wait=True)
                lockstep.await_answer(self._last_frame_stamp, self._inbox, self._resend_frame, self.sim.time, warn)
        if self._pending_ticks == 0:
            self._inbox.wait(STOP_POLL_S)

    def _ticks(self, n_max: int, stop: float = math.inf, eps: float = 0.0) -> int:
        """Up to ``n_max`` control ticks in one compiled batch, ending at the next camera frame
        (then renders it), when ``sim.time + eps >= stop``, or when a job is posted; the
        fixed-rate streams due meanwhile were logged by the batch and are published now.
        Returns the ticks run."""
        runner = self.runner
        done = runner.run_ticks(n_max, self._next_cam, 1e-9, stop, eps)
        queued = False
        if runner.n_snapshots:
            self._out.put(functools.partial(self._emit_snapshots, runner.snapshots[: runner.n_snapshots].copy()))
            queued = True
        if self.sim.data.time + 1e-9 >= self._next_cam:
            self._next_cam += self._cam_period
            self._publish_camera()
            queued = True
        if queued:
            self._out.wake()
        return done

    def _restart_schedule(self) -> None:
        """Every stream publishes at the next tick, then at its rate (simulated time)."""
        now = self.sim.time
        periods = {"joint_states": self._pub_period, "aux": self._aux_period, "clock": self._clock_period}
        self.runner.schedule = np.array([[now] * len(STREAMS), [periods[s] for s in STREAMS]])
        self._next_cam = now if self.config.camera_rate_hz > 0 else math.inf

    def _stamp(self) -> int:
        return int(round(self.sim.time * 1e9))

    @staticmethod
    def _set_stamp(stamp: Time, ns: int) -> None:
        stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)

    # Publishing: the stepping thread captures (stamp, copies of the numbers) and queues; the
    # publish thread (hiro_sim.stepping.PublishQueue) fills the messages it owns and publishes,
    # in the order queued.  The fixed-rate streams (STREAMS) are captured inside the compiled
    # batches (HandSimRunner.schedule / snapshots).  `_emit_*` run on the publish thread only.
    def _publish_clock(self) -> None:
        self._out.put(functools.partial(self._emit_clock, self._stamp()))

    def _emit_snapshots(self, rows: np.ndarray) -> None:
        """Publish the streams each snapshot row says are due (``kernels.read_snapshot``)."""
        for snap in map(read_snapshot, rows):
            stamp, mask = snap.stamp_ns, snap.mask
            if mask & STREAM_BIT_STATE:
                self._emit_state(stamp, snap.measured, snap.velocity, snap.effort)
            if mask & STREAM_BIT_AUX:
                self._emit_aux(stamp, snap.rail, snap.pose)
            if mask & STREAM_BIT_CLOCK:
                self._emit_clock(stamp)

    def _emit_clock(self, stamp: int) -> None:
        msg = self._clock_msg
        self._set_stamp(msg.clock, stamp)
        self.clock_pub.publish(msg)

    def _emit_state(self, stamp: int, position: bytes, velocity: bytes, effort: bytes) -> None:
        msg = self._state_msg
        self._set_stamp(msg.header.stamp, stamp)
        msg.position = array.array("d", position)
        msg.velocity = array.array("d", velocity)
        msg.effort = array.array("d", effort)
        self.state_pub.publish(msg)
        self._published += 1

    def _emit_aux(self, stamp: int, rail: tuple[float, float], pose_xyz_wxyz: list[float]) -> None:
        msg = self._rail_msg
        self._set_stamp(msg.header.stamp, stamp)
        msg.position = array.array("d", (rail[0],))
        msg.velocity = array.array("d", (rail[1],))
        self.rail_pub.publish(msg)
        pose = self._pose_msg
        self._set_stamp(pose.header.stamp, stamp)
        p, o = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z, o.w, o.x, o.y, o.z = pose_xyz_wxyz
        self.pose_pub.publish(pose)

    def _publish_camera(self) -> None:
        """Capture the camera now (stamp = now); with the camera thread, publish the previous
        frame (finished meanwhile) and render this one in the background."""
        stamp = self._last_frame_stamp = self._stamp()
        self._frames_captured += 1
        if self._camera_thread is not None:
            self._publish_frames(wait=False)
            self._camera_thread.submit(stamp)
            return
        t0 = time.perf_counter()
        image = self.sim.render()
        self._publish_image(image, stamp, time.perf_counter() - t0)

    def _publish_frames(self, wait: bool) -> None:
        assert self._camera_thread is not None
        frames = self._camera_thread.poll(wait=wait)
        for image, stamp, render_s in frames:
            self._publish_image(image, stamp, render_s)  # type: ignore[arg-type]
        if frames:
            self._out.wake()

    def _publish_image(self, image: np.ndarray, stamp: int, render_s: float) -> None:
        self._render_s.append(render_s)
        del self._render_s[:-200]
        self._frames += 1
        self._last_frame = (image, stamp)
        self._out.put(functools.partial(self._emit_image, image, stamp))

    def _resend_frame(self) -> None:
        self._out.put(functools.partial(self._emit_image, *self._last_frame))
        self._out.wake()

    def _emit_image(self, image: np.ndarray, stamp: int) -> None:
        self.image_pub.publish(array_to_image(image, "rgb8", stamp_ns=stamp, frame_id=topics.CAMERA_FRAME))
        self._camera_info.header.stamp = ns_to_stamp(stamp)
        self.info_pub.publish(self._camera_info)

    def _on_publish_error(self, err: BaseException) -> None:
        if not self.context.ok():  # shutting down: what was still queued cannot go out
            return
        reason = f"{type(err).__name__}: {err}"
        if reason not in self._logged:
            self._logged.add(reason)
            self.get_logger().error(f"publishing failed ({reason}); further failures like it are not logged")

    # ------------------------------------------------------------------ commands
    def _on_rail(self, msg: Float64) -> None:
        if self._lockstep is not None:
            self._commands.count(SimError("lockstep plays the episode's rail profile"), "rail_in_lockstep")
            return
        try:
            self.sim.set_rail_target(msg.data)
        except SimError as err:
            self._commands.count(err, "rail_out_of_range")

    def _on_wearer(self, msg: JointState) -> bool:
        try:
            arrays = joint_state_to_arrays(msg, allow_subset=True)
            if not arrays.present.any():
                raise JointNameError("wearer targets name no joint")
            if not np.all(np.isfinite(arrays.position[arrays.present])):
                # NaN means "keep" to the runner: a non-finite angle must not pass as one
                raise JointValueError("wearer targets must be finite")
            self.runner.set_wearer_targets(np.where(arrays.present, arrays.position, np.nan))
        except (JointNameError, JointValueError) as err:
            self._commands.count(err, "bad_wearer_targets")
            return False
        return True

    def _on_step_request(self, msg: UInt32) -> None:
        if self.config.time_mode not in ("stepped", "lockstep"):
            self._commands.count(
                SimError(f"sim/step needs time_mode 'stepped' or 'lockstep', running {self.config.time_mode!r}"),
                "step_not_stepped",
            )
            return
        self._pending_ticks += int(msg.data)

    # ------------------------------------------------------------------ services
    def _on_set_mode(self, request: SetMode.Request, response: SetMode.Response) -> SetMode.Response:
        return answer_set_mode(self.runner, request, response, self.get_logger())

    def _on_select_task(self, request: SelectTask.Request, response: SelectTask.Response) -> SelectTask.Response:
        seed = int(request.seed) or int(self._rng.integers(1, 2**32))
        if self._camera_thread is not None:
            self._publish_frames(wait=True)  # the old episode's last frame goes out first
        try:
            self.runner.reset(request.task or None, seed)
        except SimError as err:
            response.success, response.message = False, str(err)
            return response
        self._restart_schedule()
        self._wall_start, self._sim_start = time.monotonic(), self.sim.time
        if self._lockstep is not None:  # a new lockstep episode: its rail profile, from now
            self._pending_ticks = 0
            self._lockstep.start_episode(self.runner, self.sim.task.name, seed, self.sim.time)
        p = self.sim.pose
        response.success = True
        response.message = (
            f"task {self.sim.task.name}, seed {seed}: object offset "
            f"({p.dx * 1e3:.1f}, {p.dy * 1e3:.1f}) mm, yaw "
            f"{math.degrees(p.yaw):.1f} deg; mode {self.runner.mode.name}"
        )
        self.get_logger().info(response.message)
        return response

    def _on_task_status(
        self, request: GetTaskStatus.Request, response: GetTaskStatus.Response
    ) -> GetTaskStatus.Response:
        status = self.sim.task_status()
        response.success = True
        response.task = self.sim.task.name
        response.task_success = bool(status.success)
        response.elapsed = float(self.sim.elapsed)
        response.detail = status.detail
        ls = self._lockstep
        response.message = "ok" if ls is None else f"ok; {format_status(ls.gate.episode, self._pending_ticks)}"
        return response

    # --------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        level, message, values = sim_diagnostics(
            self.sim,
            self.runner,
            self.config.time_mode,
            real_time_factor=(self.sim.time - self._sim_start) / max(time.monotonic() - self._wall_start, 1e-9),
            counts={"joint_states_published": self._published, "camera_frames": self._frames},
            render_s=self._render_s,
            lockstep=None if self._lockstep is None else self._lockstep.diagnostics(),
        )
        # The numbers are read here (one consistent snapshot); the message is built and sent
        # on the publish thread (~0.5 ms of message construction).
        self._out.put(functools.partial(self._emit_diagnostics, level, message, values, self._stamp()))
        self._out.wake()

    def _emit_diagnostics(self, level: bytes, message: str, values: dict[str, object], stamp: int) -> None:
        self.diag_pub.publish(
            diagnostic_array(
                f"{self.get_name()}: simulated hand", level, message, values, ns_to_stamp(stamp), hardware_id="mujoco"
            )
        )

    def destroy_node(self) -> None:
        self._inbox.close()
        self._stepper.join(timeout=10.0)
        self._out.close()  # what the stepping thread queued goes out first
        if self._camera_thread is not None:
            self._camera_thread.close()
        self.sim.close()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    return run_node(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
