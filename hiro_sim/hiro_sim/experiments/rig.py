"""Bench rigs for the paper's measurements: the generated hand plus a fixture, driven by the
driver's own controller (pure: MuJoCo + numpy).

``Simulation`` loads only the task scenes, so the rigs build their model from the same
generator (``hand_mjcf.build_hand_xml``: palm fixed in the world) and add a fixture with
ElementTree: a payload at a fingertip, a force plate, or a grasp object on a removable support.
The control path is the simulator's: joint duties from ``hiro_driver.controller.HandController``
(the PID with the driver's defaults, POSITION or PWM mode) -> ``actuation.mix_duties`` -> the
motors' deadband -> the motor actuators; the controller sees the joints through the emulator's
potentiometer model (``hiro_driver.sensor_model``: noise and 12-bit quantisation) and the
nominal calibration, exactly like the driver sees the real hand.  The "micrometer" is MuJoCo's
true fingertip position.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from hiro_driver.calibration import nominal_calibration
from hiro_driver.controller import ControllerConfig, HandController, Mode
from hiro_driver.limits import default_limits
from hiro_driver.plant import PlantParams, apply_deadband
from hiro_driver.sensor_model import PotentiometerModel
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_NAMES, NUM_JOINTS
from hiro_msgs_py.topics import PALM_FRAME
from hiro_sim.actuation import MOTOR_NAMES, mix_duties
from hiro_sim.errors import ModelLoadError
from hiro_sim.hand_mjcf import FINGERTIP_SITE, build_hand_xml

CONTROL_RATE_HZ = 500.0
"""Rate of the controller loop in the rigs (the simulator's control rate), Hz."""

PALM_UP_QUAT = (0.0, 1.0, 0.0, 0.0)
"""Palm rotated 180 deg about x: the back of the hand down, fingers flex upward (lifting)."""

Fixture = Callable[[ET.Element, ET.Element], None]
"""Adds bodies to the model: called with (mujoco root element, palm body element)."""


def rig_xml(
    fixture: Fixture | None = None,
    palm_quat: tuple[float, float, float, float] | None = None,
    palm_pos: tuple[float, float, float] = (0.0, 0.0, 0.3),
) -> str:
    """The generated hand, palm at ``palm_pos`` (world, m) with ``palm_quat`` (w, x, y, z),
    plus ``fixture``."""
    root = ET.fromstring(build_hand_xml())
    palm = root.find(f".//body[@name='{PALM_FRAME}']")
    if palm is None:
        raise ModelLoadError("the generated hand has no palm body")
    palm.set("pos", " ".join(f"{v:.6g}" for v in palm_pos))
    if palm_quat is not None:
        palm.set("quat", " ".join(f"{v:.8g}" for v in palm_quat))
    # The hand's keyframe does not know the fixture's extra joints: drop it.
    for key in root.findall("keyframe"):
        root.remove(key)
    if fixture is not None:
        fixture(root, palm)
    return ET.tostring(root, encoding="unicode")


def find_body(root: ET.Element, name: str) -> ET.Element:
    body = root.find(f".//body[@name='{name}']")
    if body is None:
        raise ModelLoadError(f"no body named {name!r} in the rig model")
    return body


@dataclass
class RigReading:
    time: float
    measured: np.ndarray  # (15,) rad, through the potentiometer model
    true: np.ndarray  # (15,) rad


class HandRig:
    """A compiled rig plus the driver's controller.  One owner; not thread-safe."""

    def __init__(
        self,
        xml: str,
        *,
        seed: int = 0,
        controller: ControllerConfig | None = None,
        control_rate_hz: float = CONTROL_RATE_HZ,
    ) -> None:
        try:
            self.model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as err:
            raise ModelLoadError(f"MuJoCo cannot compile the rig: {err}") from err
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        self._motors = np.array([m.actuator(n).id for n in MOTOR_NAMES])
        self._tips = {f: m.site(FINGERTIP_SITE.format(finger=f)).id for f in FINGER_NAMES}
        self.deadband = PlantParams().deadband
        self.calibration = nominal_calibration()
        self.sensors = PotentiometerModel(self.calibration, seed=seed)
        self.controller = HandController(controller or ControllerConfig(), default_limits())
        self.n_sub = max(1, round(1.0 / (control_rate_hz * m.opt.timestep)))
        self.dt = self.n_sub * m.opt.timestep
        mujoco.mj_forward(m, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def true_joints(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    def measured_joints(self) -> np.ndarray:
        """``(15,)`` rad as the driver would read them (noise + quantisation + calibration)."""
        return self.calibration.to_radians(self.sensors.read(self.true_joints()))

    def set_joints(self, q: npt.ArrayLike) -> None:
        """Place the hand at ``q`` (15,) rad (DIP on lambda is left to the equality)."""
        self.data.qpos[self._qpos] = np.asarray(q, dtype=np.float64)
        mujoco.mj_forward(self.model, self.data)

    def position_mode(self, targets: npt.ArrayLike | None = None) -> None:
        self.controller.set_mode(Mode.POSITION, self.time, self.measured_joints())
        if targets is not None:
            self.controller.set_joint_targets(targets, self.time)

    def set_targets(self, targets: npt.ArrayLike) -> None:
        self.controller.set_joint_targets(np.asarray(targets, dtype=np.float64), self.time)

    def pwm_mode(self, duties: npt.ArrayLike) -> None:
        self.controller.set_mode(Mode.PWM, self.time)
        self.controller.set_pwm(np.asarray(duties, dtype=np.float64), self.time)

    def run(
        self, seconds: float, on_tick: Callable[[RigReading], None] | None = None, keep_commanding: bool = True
    ) -> None:
        """Run the control loop for ``seconds`` of simulated time.  With ``keep_commanding``
        the targets are re-sent each tick (a host streaming commands; no watchdog trip)."""
        ticks = max(1, round(seconds / self.dt))
        ctrl = self.controller
        for _ in range(ticks):
            measured = self.measured_joints()
            now = self.time
            if keep_commanding:
                if ctrl.mode is Mode.POSITION:
                    ctrl.set_joint_targets(ctrl.targets, now)
                elif ctrl.mode is Mode.PWM:
                    ctrl.set_pwm(ctrl.pwm, now)
            duties = ctrl.update(now, measured)
            self.data.ctrl[self._motors] = apply_deadband(mix_duties(duties), self.deadband)
            mujoco.mj_step(self.model, self.data, nstep=self.n_sub)
            if on_tick is not None:
                on_tick(RigReading(self.time, measured, self.true_joints()))

    def tip(self, finger: str) -> np.ndarray:
        """World position of ``finger``'s fingertip site, m."""
        return self.data.site_xpos[self._tips[finger]].copy()

    def warnings(self) -> dict[str, int]:
        return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(self.data.warning) if w.number}


def joint_vector(**values: float) -> np.ndarray:
    """``(15,)`` zeros with the named joints (``index_pip=0.3``) set, rad."""
    q = np.zeros(NUM_JOINTS)
    for name, value in values.items():
        q[JOINT_NAMES.index(name)] = value
    return q


def deg(x: float) -> float:
    return math.radians(x)
