"""The hand's actuators from the ``actuation`` section of ``config/hand.yaml`` (pure, typed).

Each of the 15 joints (canonical order, ``<finger>_{mcp_roll, mcp_pitch, pip}``) is driven by
gear motors winding tendons on spools.  Per motor, the torque-speed line of a brushed DC gear
motor at duty ``u`` (the PWM fraction after the deadband)::

    tau_m = u * stall_torque - (stall_torque / no_load_speed) * omega_m

Per tendon, a spool of radius ``r_s`` pulls a joint pulley (lever) of radius ``r_j``: the joint
turns ``r_s / r_j`` times slower than the motor and gets ``r_j / r_s`` times its torque
(``ratio = r_j / r_s``).  PIP: one wire.  MCP: both wires pull pitch together and roll
differentially (the firmware's ``left = pitch + roll``, ``right = pitch - roll``), so a joint
duty on pitch or roll drives two motors.  Hence per joint::

    stall torque  = n_wires * ratio * stall_torque      (n_wires 2 for MCP pitch/roll, 1 for PIP)
    no-load speed = no_load_speed / ratio

``ActuatorParams`` derives these and the reflected back-EMF damping and rotor inertia; the MCU
emulator's plant, the MuJoCo model and the URDF read them from here (one source of truth).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import yaml

from hiro_kinematics.errors import HandModelError
from hiro_kinematics.hand_model import default_hand_path
from hiro_msgs_py.joints import FINGER_NAMES, NUM_JOINTS
from hiro_msgs_py.validation import require_positive

JOINT_KINDS: Final[tuple[str, ...]] = ("mcp_roll", "mcp_pitch", "pip")
"""The actuated joints of one finger, in canonical order."""

WIRES_PER_JOINT: Final[dict[str, int]] = {"mcp_roll": 2, "mcp_pitch": 2, "pip": 1}
"""How many motors a unit duty on the joint drives (the MCP wires are mixed)."""

RPM: Final[float] = 2.0 * math.pi / 60.0
"""rad/s per rpm."""


def _require_positive(path: str, value: object, reason: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise HandModelError(f"{path}: must be a number, got {value!r}")
    return require_positive(f"{path}:", value, HandModelError, reason)


@dataclass(frozen=True)
class MotorParams:
    """One gear motor at its output shaft: N*m, rad/s, s; ``deadband`` a duty in [0, 1)."""

    rated_torque: float
    stall_torque: float
    no_load_speed: float
    time_constant: float
    deadband: float

    def __post_init__(self) -> None:
        p = "actuation.motor"
        _require_positive(f"{p}.rated_torque", self.rated_torque, "a motor with no torque lifts nothing")
        _require_positive(f"{p}.stall_torque", self.stall_torque, "the torque-speed line starts at the stall torque")
        _require_positive(f"{p}.no_load_speed_rpm", self.no_load_speed, "the line ends at the no-load speed")
        _require_positive(f"{p}.time_constant", self.time_constant, "a motor has rotor inertia")
        if self.stall_torque < self.rated_torque:
            raise HandModelError(
                f"{p}.stall_torque: must be >= rated_torque {self.rated_torque} (the rated point lies on the "
                f"torque-speed line, below stall), got {self.stall_torque}"
            )
        if not (math.isfinite(self.deadband) and 0.0 <= self.deadband < 1.0):
            raise HandModelError(f"{p}.deadband: must be a duty in [0, 1), got {self.deadband!r}")

    @property
    def damping(self) -> float:
        """Back-EMF damping at the motor's output, N*m*s/rad: the slope of the line."""
        return self.stall_torque / self.no_load_speed

    @property
    def inertia(self) -> float:
        """Rotor inertia reflected to the output shaft, kg*m^2 (time constant * damping)."""
        return self.time_constant * self.damping


@dataclass(frozen=True)
class TransmissionParams:
    """Tendon radii, m: the spool on the motor and the pulley (lever arm) at each joint."""

    spool_radius: float
    pip_pulley_radius: float
    mcp_pitch_pulley_radius: float
    mcp_roll_lever: float

    def __post_init__(self) -> None:
        p = "actuation.transmission"
        reason = "the transmission ratio pulley / spool must be > 0"
        for name in ("spool_radius", "pip_pulley_radius", "mcp_pitch_pulley_radius", "mcp_roll_lever"):
            _require_positive(f"{p}.{name}", getattr(self, name), reason)

    def ratio(self, kind: str) -> float:
        """Joint torque per motor torque of one wire (= motor speed per joint speed)."""
        radius = {
            "pip": self.pip_pulley_radius,
            "mcp_pitch": self.mcp_pitch_pulley_radius,
            "mcp_roll": self.mcp_roll_lever,
        }
        if kind not in radius:
            raise HandModelError(f"unknown joint kind {kind!r}; expected one of {JOINT_KINDS}")
        return radius[kind] / self.spool_radius


@dataclass(frozen=True)
class ActuatorParams:
    """The ``actuation`` section: motor, transmission and return springs (N*m/rad)."""

    motor: MotorParams
    transmission: TransmissionParams
    return_spring_stiffness: float
    source: str = ""

    def __post_init__(self) -> None:
        value = self.return_spring_stiffness
        if isinstance(value, bool) or not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
            raise HandModelError(f"actuation.return_spring_stiffness: must be finite and >= 0 N*m/rad, got {value!r}")

    def _per_joint(self, per_kind: Mapping[str, float]) -> np.ndarray:
        arr = np.array([per_kind[k] for _ in FINGER_NAMES for k in JOINT_KINDS], dtype=np.float64)
        assert arr.shape == (NUM_JOINTS,)
        arr.setflags(write=False)
        return arr

    def joint_stall_torque(self) -> np.ndarray:
        """``(15,)`` N*m at each joint at duty 1, standing still."""
        m, t = self.motor, self.transmission
        return self._per_joint({k: WIRES_PER_JOINT[k] * t.ratio(k) * m.stall_torque for k in JOINT_KINDS})

    def joint_rated_torque(self) -> np.ndarray:
        """``(15,)`` N*m at each joint with its motors at their rated torque."""
        m, t = self.motor, self.transmission
        return self._per_joint({k: WIRES_PER_JOINT[k] * t.ratio(k) * m.rated_torque for k in JOINT_KINDS})

    def joint_no_load_speed(self) -> np.ndarray:
        """``(15,)`` rad/s of each joint at duty 1 with no load."""
        m, t = self.motor, self.transmission
        return self._per_joint({k: m.no_load_speed / t.ratio(k) for k in JOINT_KINDS})

    def spring_duty_per_rad(self) -> np.ndarray:
        """``(15,)`` the return spring as the duty that balances it per radian (1/rad)."""
        return self.return_spring_stiffness / self.joint_stall_torque()


def _section(data: Mapping[str, Any], key: str, path: str) -> Mapping[str, Any]:
    value = data.get(key) if isinstance(data, Mapping) else None
    if not isinstance(value, Mapping):
        raise HandModelError(f"{path}.{key}: missing or not a mapping (got {value!r})" if path else f"{key}: missing")
    return value


def _key(data: Mapping[str, Any], key: str, path: str) -> Any:
    if key not in data:
        raise HandModelError(f"{path}.{key}: missing")
    return data[key]


def actuator_params_from_dict(data: Mapping[str, Any], source: str = "") -> ActuatorParams:
    """The ``actuation`` section of a parsed hand description (HandModelError naming the key
    path and the reason when a value is missing or inconsistent)."""
    where = f"{source}: " if source else ""
    try:
        act = _section(data, "actuation", "")
        motor_raw = _section(act, "motor", "actuation")
        trans_raw = _section(act, "transmission", "actuation")
        mp, tp = "actuation.motor", "actuation.transmission"
        rpm = _require_positive(
            f"{mp}.no_load_speed_rpm", _key(motor_raw, "no_load_speed_rpm", mp), "the line ends at the no-load speed"
        )
        motor = MotorParams(
            rated_torque=_key(motor_raw, "rated_torque", mp),
            stall_torque=_key(motor_raw, "stall_torque", mp),
            no_load_speed=rpm * RPM,
            time_constant=_key(motor_raw, "time_constant", mp),
            deadband=float(_key(motor_raw, "deadband", mp)),
        )
        names = ("spool_radius", "pip_pulley_radius", "mcp_pitch_pulley_radius", "mcp_roll_lever")
        transmission = TransmissionParams(**{n: _key(trans_raw, n, tp) for n in names})
        return ActuatorParams(motor, transmission, _key(act, "return_spring_stiffness", "actuation"), source=source)
    except (TypeError, ValueError) as err:
        if isinstance(err, HandModelError):
            raise HandModelError(f"{where}{err}") from err
        raise HandModelError(f"{where}actuation: {err}") from err


@functools.lru_cache(maxsize=1)
def _installed() -> ActuatorParams:
    return load_actuator_params(default_hand_path())


def load_actuator_params(path: str | Path | None = None) -> ActuatorParams:
    """The actuators of the hand description at ``path`` (``None``: the installed
    ``hand.yaml``, cached)."""
    if path is None:
        return _installed()
    source = Path(path)
    try:
        data = yaml.safe_load(source.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise HandModelError(f"cannot read hand description {source}: {err}") from err
    return actuator_params_from_dict(data, source=str(source))
