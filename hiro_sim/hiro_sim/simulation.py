"""The physics core of the simulator (pure: MuJoCo and numpy, no ROS).

    sim = Simulation("cup", seed=3)
    sim.set_rail_target(0.05)                    # metres of gap between open hand and table
    sim.step(joint_duties, n_steps=2)            # (15,) duties in canonical joint order
    q = sim.joint_positions()                    # (15,) rad, true angles (no sensor noise)
    image = sim.render()                         # (160, 320, 3) uint8 from the hand camera
    status = sim.task_status()                   # the task's success detector

The model files are the generated ones in ``models/hiro_hand`` (see ``model_builder``).  Duties go through
``actuation.mix_duties`` (joint space -> the 15 motors) and the motors' deadband (``hiro_driver.plant.apply_deadband``)
into the motor actuators (``batch_buffers``: the compiled batch's state); in TEACH the glove actuators pull the joints.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

from hiro_driver.plant import PlantParams  # noqa: E402
from hiro_msgs_py.joint_order import require_shape  # noqa: E402
from hiro_msgs_py.joints import DIP_JOINT_NAMES, FINGER_NAMES, JOINT_NAMES  # noqa: E402
from hiro_msgs_py.tasks import CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX  # noqa: E402
from hiro_msgs_py.topics import PALM_FRAME, RAIL_JOINT_NAME  # noqa: E402
from hiro_sim.actuation import MOTOR_NAMES, MotorCommands  # noqa: E402
from hiro_sim.camera import make_renderer  # noqa: E402
from hiro_sim.errors import ModelLoadError, SimConfigError  # noqa: E402
from hiro_sim.hand_mjcf import CAMERA_NAME, FINGERTIP_SITE, GLOVE_GROUP, MOTOR_GROUP  # noqa: E402
from hiro_sim.kernels import OBS_TIME, SimBuffers  # noqa: E402
from hiro_sim.model_builder import source_model_dir  # noqa: E402
from hiro_sim.objects import ObjectPose, sample_pose  # noqa: E402
from hiro_sim.rig_setup import RAIL_MAX_SPEED_MPS, RAIL_TRAVEL_M  # noqa: E402
from hiro_sim.success import DetectorStatus, ObjectObservation  # noqa: E402
from hiro_sim.tasks import TaskSpec, task_spec  # noqa: E402

DETECTOR_PERIOD_S = 0.01
"""The success detector samples the object every 10 ms of simulated time (cheap enough for
the 2 s hold and 1 deg rotation thresholds, and keeps it off the per-step cost)."""


def model_dir() -> Path:
    """The installed ``share/hiro_sim/models/hiro_hand``, else the source tree's copy."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            installed = Path(get_package_share_directory("hiro_sim")) / "models" / "hiro_hand"
            if (installed / "hiro_hand.xml").is_file():
                return installed
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return source_model_dir()


def load_model(file_name: str, directory: Path | None = None) -> mujoco.MjModel:
    """Compile one generated model file (ModelLoadError with MuJoCo's message on failure)."""
    path = (directory or model_dir()) / file_name
    if not path.is_file():
        raise ModelLoadError(f"model file {path} does not exist (run `ros2 run hiro_sim generate_model`)")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as err:
        raise ModelLoadError(f"MuJoCo cannot load {path}: {err}") from err


def warning_counts(data: mujoco.MjData) -> dict[str, int]:
    """MuJoCo warnings raised so far, by name (empty when there were none)."""
    counts = data.warning.number  # one array read (indexing data.warning[i] costs ~50 us each)
    return {mujoco.mjtWarning(i).name: int(n) for i, n in enumerate(counts) if n}


@dataclass(frozen=True)
class RailState:
    position: float  # m
    velocity: float  # m/s
    target: float  # m, the commanded height the carriage is moving to


class Simulation:
    """One scene (task) of the paper's set-up.  Not thread-safe: one owner drives it."""

    def __init__(
        self,
        task: str = "cup",
        seed: int = 0,
        *,
        directory: Path | None = None,
        camera_size: tuple[int, int] = (CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX),
        rail_max_speed: float = RAIL_MAX_SPEED_MPS,
    ) -> None:
        if not rail_max_speed > 0:
            raise SimConfigError(f"rail_max_speed must be > 0 m/s, got {rail_max_speed}")
        if camera_size[0] <= 0 or camera_size[1] <= 0:
            raise SimConfigError(f"camera size must be positive, got {camera_size}")
        self.directory = directory
        self.camera_size = camera_size
        self.rail_max_speed = rail_max_speed
        self.deadband = PlantParams().deadband
        self._motor_commands = MotorCommands(self.deadband)
        self._renderer: mujoco.Renderer | None = None
        self._task: TaskSpec | None = None
        self.reset(task, seed)

    # --------------------------------------------------------------------- loading
    def _load(self, spec: TaskSpec) -> None:
        self.model = load_model(f"scene_{spec.name}.xml", self.directory)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._key_home = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
        self._joint_qpos = np.array([m.jnt_qposadr[self._id("joint", n)] for n in JOINT_NAMES])
        self._joint_qvel = np.array([m.jnt_dofadr[self._id("joint", n)] for n in JOINT_NAMES])
        self._dip_qpos = np.array([m.jnt_qposadr[self._id("joint", n)] for n in DIP_JOINT_NAMES])
        self._motor_ids = np.array([self._id("actuator", n) for n in MOTOR_NAMES])
        first = int(self._motor_ids[0])
        contiguous = np.array_equal(self._motor_ids, np.arange(first, first + len(MOTOR_NAMES)))
        self._motor_ctrl = self.data.ctrl[first : first + len(MOTOR_NAMES)] if contiguous else None  # a view
        self._motor_buf = np.zeros(len(MOTOR_NAMES))
        self._ctrl = self.data.ctrl  # a view of MjData's buffer (valid while self.data lives)
        self._glove_ids = np.array([self._id("actuator", f"{n}_glove") for n in JOINT_NAMES])
        self._rail_act = self._id("actuator", f"{RAIL_JOINT_NAME}_stepper")
        rail_joint = self._id("joint", RAIL_JOINT_NAME)
        self._rail_qpos, self._rail_qvel = m.jnt_qposadr[rail_joint], m.jnt_dofadr[rail_joint]
        self._palm_body = self._id("body", PALM_FRAME)
        self._tip_sites = np.array([self._id("site", FINGERTIP_SITE.format(finger=f)) for f in FINGER_NAMES])
        self.camera_id: int = self._id("camera", CAMERA_NAME)
        """MuJoCo id of the hand camera (what a renderer's ``update_scene`` takes)."""
        obj = spec.obj
        self._object_body = self._id("body", obj.name)
        if obj.geometry.hinged:
            hinge = self._id("joint", f"{obj.name}_handle")
            self._hinge_qpos: int | None = int(m.jnt_qposadr[hinge])
            self._free_qpos: int | None = None
            self._faucet_base = self._id("body", f"{obj.name}_base")
            self._faucet_base_pos = m.body_pos[self._faucet_base].copy()
        else:
            free = self._id("joint", f"{obj.name}_free")
            self._free_qpos, self._hinge_qpos = int(m.jnt_qposadr[free]), None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _id(self, kind: str, name: str) -> int:
        obj = {
            "joint": mujoco.mjtObj.mjOBJ_JOINT,
            "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
            "body": mujoco.mjtObj.mjOBJ_BODY,
            "site": mujoco.mjtObj.mjOBJ_SITE,
            "camera": mujoco.mjtObj.mjOBJ_CAMERA,
        }[kind]
        i = mujoco.mj_name2id(self.model, obj, name)
        if i < 0:
            raise ModelLoadError(f"the model has no {kind} named {name!r}")
        return int(i)

    # ----------------------------------------------------------------------- reset
    @property
    def task(self) -> TaskSpec:
        assert self._task is not None
        return self._task

    def reset(self, task: str | None = None, seed: int = 0) -> ObjectPose:
        """Start a fresh episode of ``task`` (default: the current one), object pose drawn
        from ``seed``.  Returns the pose offset applied."""
        spec = task_spec(task) if task is not None else self.task
        self._carry_time = float(self.data.time) if self._task is not None else 0.0
        if self._task is None or spec.name != self._task.name:
            self._load(spec)
            self._task = spec
        now = self._carry_time
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._key_home)
        # Simulated time never runs backwards across episodes (it drives /clock).
        d.time = now
        pose = sample_pose(spec.obj, seed)
        if self._free_qpos is not None:
            a = self._free_qpos
            d.qpos[a] += pose.dx
            d.qpos[a + 1] += pose.dy
            yaw = spec.obj.yaw + pose.yaw
            d.qpos[a + 3 : a + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        else:
            assert self._hinge_qpos is not None
            m.body_pos[self._faucet_base] = self._faucet_base_pos + (pose.dx, pose.dy, 0.0)
            d.qpos[self._hinge_qpos] = spec.obj.yaw + pose.yaw
        self.seed = seed
        self.pose = pose
        self._rail_goal = float(d.ctrl[self._rail_act])
        self.set_glove(False)
        mujoco.mj_forward(m, d)
        self._detector = spec.detector()
        self._detector.reset(self.object_observation())
        self._detector.advance(self.object_observation())
        self._status: DetectorStatus | None = None  # the detector's status(), when asked
        self._next_detect = float(d.time)
        self.episode_start = float(d.time)
        return pose

    # ------------------------------------------------------------------------ step
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def step(self, joint_duties: npt.ArrayLike | None = None, n_steps: int = 1) -> None:
        """Hold ``joint_duties`` ((15,) canonical order; None = keep the last) for ``n_steps`` physics
        steps, move the rail toward its target, then feed the success detector (``advance``)."""
        if joint_duties is not None:
            # actuation.mix_duties then hiro_driver.plant.apply_deadband, fused (MotorCommands).
            if self._motor_ctrl is not None:
                self._motor_commands(joint_duties, self._motor_ctrl)
            else:
                self.data.ctrl[self._motor_ids] = self._motor_commands(joint_duties, self._motor_buf)
        self.advance(n_steps)

    def motor_command_buffer(self) -> tuple[np.ndarray, bool]:
        """Where motor duties (``MOTOR_NAMES`` order) go: ``(buffer, direct)``; ``direct``: the motors' slice of
        ``data.ctrl`` (usual), else call ``apply_motor_buffer()`` after writing it (and no ``batch_buffers``)."""
        return (self._motor_buf, False) if self._motor_ctrl is None else (self._motor_ctrl, True)

    def apply_motor_buffer(self) -> None:
        """Copy the motor buffer into ``data.ctrl`` (only needed when not ``direct``)."""
        self.data.ctrl[self._motor_ids] = self._motor_buf

    def advance(self, n_steps: int = 1) -> None:
        """``n_steps`` physics steps with the motor commands as they are: move the rail toward
        its target, step, then feed the success detector (every ``DETECTOR_PERIOD_S``)."""
        d = self.data
        ctrl = self._ctrl
        target = float(ctrl[self._rail_act])
        if target != self._rail_goal:
            max_move = self.rail_max_speed * self.timestep * n_steps
            target += float(np.clip(self._rail_goal - target, -max_move, max_move))
            ctrl[self._rail_act] = target
        mujoco.mj_step(self.model, d, nstep=int(n_steps))
        if d.time >= self._next_detect - 1e-9:
            self._next_detect = d.time + DETECTOR_PERIOD_S
            self._detector.advance(self.object_observation())
            self._status = None

    def batch_buffers(self) -> SimBuffers:
        """What the compiled batch (``hiro_sim.kernels.sim_ticks``) steps: views of ``data``, indices into it
        (valid until a task switch), rail goal, next detector time; it needs ``motor_command_buffer`` direct."""
        m, d, hinge = self.model, self.data, self._hinge_qpos
        motors = self.motor_command_buffer()[0]
        return SimBuffers(
            m._address,
            d._address,
            self.timestep,
            d.qpos,
            d.qvel,
            d.qfrc_actuator,
            d.ctrl,
            d.xpos,
            d.xquat,
            self._joint_qpos,
            self._joint_qvel,
            motors,
            self._motor_commands.block,
            self._rail_act,
            int(self._rail_qpos),
            int(self._rail_qvel),
            self._object_body,
            -1 if hinge is None else hinge,
            self._rail_goal,
            self._next_detect,
        )

    def feed_detector(self, observations: np.ndarray) -> None:
        """Feed the success detector logged observations, oldest first (``OBS_*`` rows of ``hiro_sim.kernels``),
        and move its next sample time on from the last one: what ``advance`` would have done one by one."""
        if len(observations):
            self._next_detect = float(observations[-1, OBS_TIME]) + DETECTOR_PERIOD_S
            self._detector.advance_rows(observations)
            self._status = None

    # -------------------------------------------------------------------- hand state
    def joint_positions(self, out: np.ndarray | None = None) -> np.ndarray:
        """``(15,)`` true joint angles, canonical order, rad (a new array, or ``out``)."""
        if out is None:
            return self.data.qpos[self._joint_qpos]  # fancy indexing copies
        return self.data.qpos.take(self._joint_qpos, out=out)

    def joint_velocities(self, out: np.ndarray | None = None) -> np.ndarray:
        """``(15,)`` joint velocities, canonical order, rad/s (a new array, or ``out``)."""
        if out is None:
            return self.data.qvel[self._joint_qvel]  # fancy indexing copies
        return self.data.qvel.take(self._joint_qvel, out=out)

    def joint_efforts(self, out: np.ndarray | None = None) -> np.ndarray:
        """``(15,)`` motor torque at each joint (N*m): the actuators' generalised forces
        (a new array, or ``out``)."""
        if out is None:
            return self.data.qfrc_actuator[self._joint_qvel]  # fancy indexing copies
        return self.data.qfrc_actuator.take(self._joint_qvel, out=out)

    def dip_positions(self) -> np.ndarray:
        """``(4,)`` DIP angles (index, middle, ring, little), rad."""
        return self.data.qpos[self._dip_qpos]  # fancy indexing copies

    def fingertips_palm(self) -> np.ndarray:
        """``(5, 3)`` fingertip positions in the palm frame, m (finger order)."""
        d = self.data
        rot = d.xmat[self._palm_body].reshape(3, 3)
        return (d.site_xpos[self._tip_sites] - d.xpos[self._palm_body]) @ rot

    def set_glove(self, active: bool, targets: npt.ArrayLike | None = None) -> None:
        """Enable/disable the wearer's glove actuators; ``targets`` (15,) rad (NaN: keep)."""
        # The glove on, the board's H-bridges are in standby: the motors neither drive nor
        # brake (their back-EMF line is off); the glove off, the motors are back.
        glove, motors = 1 << GLOVE_GROUP, 1 << MOTOR_GROUP
        if active:
            self.model.opt.disableactuator = (self.model.opt.disableactuator & ~glove) | motors
        else:
            self.model.opt.disableactuator = (self.model.opt.disableactuator | glove) & ~motors
        if targets is not None:
            t = require_shape(targets, field="wearer targets")
            ctrl = self.data.ctrl
            keep = ~np.isfinite(t)
            ctrl[self._glove_ids] = np.where(keep, ctrl[self._glove_ids], t)

    @property
    def glove_active(self) -> bool:
        return not bool(self.model.opt.disableactuator & (1 << GLOVE_GROUP))

    # --------------------------------------------------------------------------- rail
    def set_rail_target(self, position: float) -> None:
        """Carriage height target, m in [0, 450 mm] (SimConfigError outside)."""
        p = float(position)
        if not (math.isfinite(p) and 0.0 <= p <= RAIL_TRAVEL_M):
            raise SimConfigError(f"rail target must be within [0, {RAIL_TRAVEL_M}] m, got {position}")
        self._rail_goal = p

    def rail_position_velocity(self) -> tuple[float, float]:
        """The carriage's ``(position m, velocity m/s)`` (``rail_state`` without the target)."""
        d = self.data
        return float(d.qpos[self._rail_qpos]), float(d.qvel[self._rail_qvel])

    def rail_state(self) -> RailState:
        return RailState(*self.rail_position_velocity(), self._rail_goal)

    # ------------------------------------------------------------------------- object
    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The task object's world pose: ``(3,)`` position (m) and ``(4,)`` quat (w, x, y, z)."""
        d = self.data
        return d.xpos[self._object_body].copy(), d.xquat[self._object_body].copy()

    def object_pose_list(self) -> list[float]:
        """``object_pose`` as one list ``[x, y, z, qw, qx, qy, qz]`` (m; what messages take)."""
        d, b = self.data, self._object_body
        return d.xpos[b].tolist() + d.xquat[b].tolist()

    def object_observation(self) -> ObjectObservation:
        pos, quat = self.object_pose()
        hinge = 0.0 if self._hinge_qpos is None else float(self.data.qpos[self._hinge_qpos])
        return ObjectObservation(self.time, pos, quat, hinge)

    def task_status(self) -> DetectorStatus:
        """The success detector's verdict after the last step."""
        if self._status is None:  # (its text is built only when asked)
            self._status = self._detector.status()
        return self._status

    @property
    def elapsed(self) -> float:
        """Simulated time since the episode started, s."""
        return self.time - self.episode_start

    def warnings(self) -> dict[str, int]:
        return warning_counts(self.data)

    # ------------------------------------------------------------------------- camera
    def render(self) -> np.ndarray:
        """The hand camera's image: ``(H, W, 3)`` uint8 RGB (default 160 x 320)."""
        if self._renderer is None:
            self._renderer = make_renderer(self.model, self.camera_size)
        self._renderer.update_scene(self.data, camera=self.camera_id)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
