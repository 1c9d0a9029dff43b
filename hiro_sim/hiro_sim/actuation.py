"""The 15 motors of the HIRO Hand and how their PWM duties reach the joints (pure).

Paper, Sec. III-A and Fig. 4: each finger is pulled by three wires, each wound on the axle
sleeve of one planetary gear motor (rated 0.784 N*m at the output):

* the **PIP wire** flexes the PIP joint (reduction ratio 1:1, so joint torque = motor torque);
* the **left and right MCP wires**: pulling both by the same amount bends MCP pitch, pulling
  them differentially rolls the MCP (roll limited to 40 degrees).

The driver's controller works in joint space: it produces one duty per actuated joint
(``(15,)`` in canonical order ``<finger>_{mcp_roll, mcp_pitch, pip}``).  ``mix_duties`` turns
these into the 15 motor duties the way the hand's firmware does:
``left = pitch + roll``, ``right = pitch - roll`` (each clipped to [-1, 1]), ``pip = pip``.
In the MuJoCo model the two MCP wires are fixed tendons
``L_left = 0.5 q_pitch + 0.5 q_roll`` and ``L_right = 0.5 q_pitch - 0.5 q_roll``, each driven by
a motor of gear ``RATED_TORQUE_NM``; so an unsaturated duty ``u`` on one joint yields exactly
``u * RATED_TORQUE_NM`` on that joint, and the shared motors saturate together as on the hand
(``|u_pitch| + |u_roll| <= 1`` before clipping).

Wires are modelled as bidirectional: a negative duty unwinds the spool and the extension
springs keep the wire taut, which the model lumps into a signed tendon force.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

from hiro_driver.kernels import motor_commands
from hiro_msgs_py.joint_order import require_shape
from hiro_msgs_py.joints import FINGER_NAMES, NUM_JOINTS

RATED_TORQUE_NM: Final[float] = 0.784
"""Rated output torque of one gear motor (paper), N*m: the torque at duty 1."""

TENDON_COEF: Final[float] = 0.5
"""Lever ratio of each MCP wire on MCP pitch and on MCP roll (see module docstring)."""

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


def joint_torques(motor_duties: npt.ArrayLike) -> np.ndarray:
    """Motor duties -> ``(15,)`` joint torques (N*m, canonical order) as the tendons apply them.

    The reference the MuJoCo model is tested against (no friction, no saturation of the
    wires themselves).
    """
    m = np.asarray(motor_duties, dtype=np.float64).reshape(-1, 3) * RATED_TORQUE_NM
    tau = np.empty_like(m)
    tau[:, 0] = TENDON_COEF * (m[:, 0] - m[:, 1])
    tau[:, 1] = TENDON_COEF * (m[:, 0] + m[:, 1])
    tau[:, 2] = m[:, 2]
    return tau.reshape(NUM_JOINTS)
