"""The 15 motors of the HIRO Hand and how their PWM duties reach the joints (pure).

Paper, Sec. III-A and Fig. 4: each finger is pulled by three wires, each wound on the axle
sleeve of one planetary gear motor (rated 0.784 N*m at the output):

* the **PIP wire** flexes the PIP joint (reduction ratio 1:1);
* the **left and right MCP wires**: pulling both by the same amount bends MCP pitch, pulling
  them differentially rolls the MCP (roll limited to 40 degrees).

The motors' torque-speed line and the tendon radii are the hand description's ``actuation``
section (``hiro_kinematics.actuator_params``).  The driver's controller works in joint space:
one duty per actuated joint (``(15,)`` in canonical order ``<finger>_{mcp_roll, mcp_pitch,
pip}``).  ``mix_duties`` turns these into the 15 motor duties the way the hand's firmware
does: ``left = pitch + roll``, ``right = pitch - roll`` (each clipped to [-1, 1]), ``pip = pip``.
In the MuJoCo model every wire is a fixed tendon whose length is the motor's angle (rad):
``L_left = k_p q_pitch + k_r q_roll``, ``L_right = k_p q_pitch - k_r q_roll``, ``L_pip = k_pip
q_pip`` with ``k = pulley radius / spool radius`` (``tendon_coefficients``), each driven by its
motor's torque-speed line; so at rest an unsaturated duty ``u`` on one joint yields
``u * joint stall torque`` on that joint (``joint_torques``), and the shared MCP motors saturate
together as on the hand (``|u_pitch| + |u_roll| <= 1`` before clipping).

Wires are modelled as bidirectional: a negative duty unwinds the spool and the extension
springs keep the wire taut, which the model lumps into a signed tendon force.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

from hiro_driver.kernels import motor_commands
from hiro_kinematics.actuator_params import ActuatorParams, load_actuator_params
from hiro_msgs_py.joint_order import require_shape
from hiro_msgs_py.joints import FINGER_NAMES, NUM_JOINTS


def tendon_coefficients(params: ActuatorParams | None = None) -> dict[str, float]:
    """Motor angle per joint angle of each wire: ``{"mcp_pitch", "mcp_roll", "pip"}`` -> ratio."""
    t = (params or load_actuator_params()).transmission
    return {kind: t.ratio(kind) for kind in ("mcp_pitch", "mcp_roll", "pip")}


MOTOR_KINDS: Final[tuple[str, ...]] = ("mcp_left", "mcp_right", "pip")
"""The three motors of one finger, in motor order."""

MOTOR_NAMES: Final[tuple[str, ...]] = tuple(f"{finger}_{kind}_motor" for finger in FINGER_NAMES for kind in MOTOR_KINDS)
"""The 15 motors (MuJoCo actuator names), finger-major like the joints."""


def _mixing_matrix() -> np.ndarray:
    mix = np.zeros((NUM_JOINTS, NUM_JOINTS))
    for f in range(NUM_JOINTS // 3):
        roll, pitch, pip = 3 * f, 3 * f + 1, 3 * f + 2
        mix[3 * f, [pitch, roll]] = (1.0, 1.0)  # left wire = pitch + roll
        mix[3 * f + 1, [pitch, roll]] = (1.0, -1.0)  # right wire = pitch - roll
        mix[3 * f + 2, pip] = 1.0
    return mix


MIXING: Final[np.ndarray] = _mixing_matrix()
"""``(15, 15)``: motor duties (MOTOR_NAMES order) = MIXING @ joint duties (before clipping)."""


def mix_duties(joint_duties: npt.ArrayLike) -> np.ndarray:
    """Joint-space duties -> motor duties.

    ``joint_duties``: ``(15,)`` in canonical joint order (roll, pitch, pip per finger), in
    [-1, 1] (values outside are clipped).  Returns ``(15,)`` float64 motor duties in
    ``MOTOR_NAMES`` order (left, right, pip per finger), each in [-1, 1].
    """
    u = np.asarray(joint_duties, dtype=np.float64)
    if u.shape != (NUM_JOINTS,):
        u = require_shape(u, field="duties")
    motors = MIXING @ np.clip(u, -1.0, 1.0)
    return np.clip(motors, -1.0, 1.0, out=motors)


class MotorCommands:
    """``apply_deadband(mix_duties(u), deadband)`` for one ``(15,)`` duty vector per call, in
    preallocated buffers (the simulator's per-control-period path): ``kernels.motor_commands``.

    Same numbers as the two functions (they are the reference; a test keeps the two equal).
    ``deadband``: scalar or ``(15,)`` duty, per motor."""

    def __init__(self, deadband: npt.ArrayLike) -> None:
        self.deadband = np.asarray(deadband, dtype=np.float64)
        d = np.broadcast_to(self.deadband, (NUM_JOINTS,))
        self.block = np.ascontiguousarray(np.stack((d, 1.0 - d)))
        """``(2, 15)`` deadband and 1 - deadband (``kernels.DEADBAND`` rows)."""

    def __call__(self, joint_duties: npt.ArrayLike, out: np.ndarray) -> np.ndarray:
        """Write the 15 motor commands (``MOTOR_NAMES`` order, in [-1, 1]) into ``out``."""
        u = np.ascontiguousarray(joint_duties, dtype=np.float64)
        if u.shape != (NUM_JOINTS,):
            u = require_shape(u, field="duties")
        motor_commands(u, self.block, out)
        return out


def joint_torques(motor_duties: npt.ArrayLike, params: ActuatorParams | None = None) -> np.ndarray:
    """Motor duties -> ``(15,)`` joint torques (N*m, canonical order) as the tendons apply them
    at rest (zero speed: each motor at ``duty * stall_torque``).

    The reference the MuJoCo model is tested against (no friction, no saturation of the
    wires themselves).
    """
    p = params or load_actuator_params()
    k = tendon_coefficients(p)
    m = np.asarray(motor_duties, dtype=np.float64).reshape(-1, 3) * p.motor.stall_torque
    tau = np.empty_like(m)
    tau[:, 0] = k["mcp_roll"] * (m[:, 0] - m[:, 1])
    tau[:, 1] = k["mcp_pitch"] * (m[:, 0] + m[:, 1])
    tau[:, 2] = k["pip"] * m[:, 2]
    return tau.reshape(NUM_JOINTS)
