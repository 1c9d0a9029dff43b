"""The 15 motor-gear-tendon-spring plants of the hand (pure, used by the MCU emulator).

Per joint, with ``u`` the applied duty in [-1, 1] and ``q`` the joint angle (rad)::

    u_eff  = deadband(u)                               # PWM below the deadband does not turn it
    tau_m * dv/dt = v_max * (u_eff - k_spring * (q - q_rest)) - v     # first-order motor
    dq/dt  = v,  q clamped to [lower, upper] (hitting a stop zeroes v)

This is the torque-speed line of the joint's gear motors (``hiro_kinematics.actuator_params``)
driving the joint's inertia through its tendons, divided by the line's slope: ``v_max`` is the
joint's no-load speed at full duty (motor no-load speed / transmission ratio), ``tau_m`` the
motor's mechanical time constant, and ``k_spring`` the return springs (the paper's extension
springs and MCP torsion spring) as the duty that would just balance them per radian (spring
stiffness / the joint's stall torque), so at duty 0 the spring back-drives the gear and the
joint returns to ``q_rest``.  The defaults are the hand description's ``actuation`` section, the
numbers the MuJoCo model uses.  In TEACH mode the wearer's finger moves the joint instead:
``step(..., wearer=q_w)`` pulls joints with finite ``q_w`` to it with time constant
``wearer_tau``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hiro_driver.errors import ConfigError
from hiro_driver.limits import JointLimits, default_limits
from hiro_kinematics.actuator_params import load_actuator_params
from hiro_msgs_py.joints import NUM_JOINTS


def apply_deadband(duty: npt.ArrayLike, deadband: npt.ArrayLike) -> np.ndarray:
    """Duty below ``deadband`` gives 0; above it the rest is rescaled to reach 1 at 1."""
    u = np.clip(np.asarray(duty, dtype=np.float64), -1.0, 1.0)
    d = np.asarray(deadband, dtype=np.float64)
    mag = np.maximum(np.abs(u) - d, 0.0) / (1.0 - d)
    return np.sign(u) * mag


def _joint_no_load_speed() -> np.ndarray:
    return load_actuator_params().joint_no_load_speed()


def _spring_duty_per_rad() -> np.ndarray:
    return load_actuator_params().spring_duty_per_rad()


@dataclass(frozen=True)
class PlantParams:
    """Plant constants; a scalar applies to every joint, ``v_max`` and ``k_spring`` may be
    ``(15,)``.  The defaults come from the hand description's ``actuation`` section."""

    v_max: npt.ArrayLike = field(default_factory=_joint_no_load_speed)  # rad/s, no-load, full duty
    tau_m: float = field(default_factory=lambda: load_actuator_params().motor.time_constant)  # s
    k_spring: npt.ArrayLike = field(default_factory=_spring_duty_per_rad)  # duty per rad of deflection
    deadband: float = field(default_factory=lambda: load_actuator_params().motor.deadband)  # duty
    q_rest: float = 0.0  # rad, where the springs return the joint
    wearer_tau: float = 0.03  # s, how fast the wearer's finger moves the joint in TEACH
    limits: JointLimits = field(default_factory=default_limits)

    def __post_init__(self) -> None:
        for name in ("v_max", "k_spring"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape not in ((), (NUM_JOINTS,)):
                raise ConfigError(f"{name} must be a scalar or {NUM_JOINTS} values, got shape {arr.shape}")
        v_max = np.asarray(self.v_max, dtype=np.float64)
        if not np.all(v_max > 0.0):
            raise ConfigError(f"v_max must be > 0, got {v_max.tolist()}")
        for name in ("tau_m", "wearer_tau"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.deadband < 1.0:
            raise ConfigError(f"deadband must be in [0, 1), got {self.deadband}")
        k_spring = np.asarray(self.k_spring, dtype=np.float64)
        if not np.all(k_spring >= 0.0):
            raise ConfigError(f"k_spring must be >= 0, got {k_spring.tolist()}")


class HandPlant:
    """State ``q`` (15,) rad and ``v`` (15,) rad/s; ``step`` integrates with <= 1 ms substeps."""

    MAX_SUBSTEP = 0.001

    def __init__(self, params: PlantParams | None = None, q0: npt.ArrayLike | None = None) -> None:
        self.params = params or PlantParams()
        lim = self.params.limits
        rest = lim.clip(np.full(NUM_JOINTS, self.params.q_rest))
        self.q = rest.copy() if q0 is None else lim.clip(q0)
        self.v = np.zeros(NUM_JOINTS)
        self.jammed = np.zeros(NUM_JOINTS, dtype=bool)  # injected motor stall

    def step(self, duty: npt.ArrayLike, dt: float, wearer: npt.ArrayLike | None = None) -> None:
        """Advance by ``dt`` s with ``duty`` (15,) held; ``wearer`` (15,) rad, NaN = free."""
        p = self.params
        lim = p.limits
        u = apply_deadband(duty, p.deadband)
        rest = lim.clip(np.full(NUM_JOINTS, p.q_rest))
        w = None if wearer is None else np.asarray(wearer, dtype=np.float64)
        v_max = np.asarray(p.v_max, dtype=np.float64)
        k_spring = np.asarray(p.k_spring, dtype=np.float64)
        remaining = float(dt)
        while remaining > 1e-12:
            h = min(remaining, self.MAX_SUBSTEP)
            remaining -= h
            # exact first-order response over h (stable for any tau_m)
            v_drive = v_max * (u - k_spring * (self.q - rest))
            self.v = v_drive + (self.v - v_drive) * np.exp(-h / p.tau_m)
            if w is not None:
                held = np.isfinite(w)
                if held.any():
                    pull = (np.where(held, w, self.q) - self.q) / p.wearer_tau
                    self.v = np.where(held, pull, self.v)
            self.v = np.where(self.jammed, 0.0, self.v)
            self.q = self.q + h * self.v
            at_stop = (self.q <= lim.lower) | (self.q >= lim.upper)
            self.q = lim.clip(self.q)
            self.v = np.where(at_stop, 0.0, self.v)
