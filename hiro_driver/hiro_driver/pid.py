"""The per-joint PID of the paper, vectorised over the 15 actuated joints (pure).

The paper (Sec. "Teaching the HIRO Hand ... PID-based Method") writes, per joint ``i``::

    e[i]   = q_m[i] - q_d[i]
    q_r[i] = kp[i] * e[i] + ki * sum_0^t e[i] + kd * (e[i] - pre_e[i]) / dt

with ``kp = 0.5`` and ``ki = 0.1``, ``q_m`` the measured and ``q_d`` the desired angle and
``q_r`` "the PWM output command".

Units and discrete form of the kernel (the paper states neither; ``hiro_driver.pid_presets``
converts each named reading of the paper, e.g. the literal one in potentiometer and PWM
counts, to this form):

* angles in **radians**, the output a **duty fraction** in ``[-max_duty, max_duty]`` (1.0 is
  100 % PWM), time in seconds;
* ``kp`` in duty/rad, ``ki`` in duty/(rad s), ``kd`` in duty s/rad;
* the sum is a rectangle-rule integral ``I_k = I_{k-1} + e_k dt`` so that the gains mean the same
  at any loop rate (the driver runs at 400 Hz, the simulator at its own rate);
* the derivative is the backward difference of ``e`` (zero on the first update after a reset).

**Sign convention.** A positive duty drives the motor so that it pulls its tendon and flexes the
joint (its angle increases).  With ``e = q_m - q_d`` a positive error means the joint is beyond
its target, so the duty must be negative: ``duty = -q_r``.  (Equivalently
``duty = kp (q_d - q_m) + ...``.)  The loop is then negative feedback and stable for positive gains.

**Anti-windup.** Conditional integration: the integral does not grow while the output is
saturated in the direction the error pushes it, and ``|ki * I|`` is clamped to
``integral_limit`` (duty).  The output is clamped to ``+-max_duty``.

**Implementation.** The arithmetic is one compiled kernel, ``kernels.pid_kernel`` (numba), used
by ``JointPid.update`` (the driver) and fused into the simulator's control tick
(``kernels.hand_tick``): one implementation for both.  It loops over the joints doing, per
joint, exactly the element-wise operations of the plain numpy formulation in the same order
(the simulator's ``test/test_fast_paths.py`` keeps that formulation and checks equality with ``==``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from hiro_driver.errors import ConfigError
from hiro_driver.kernels import STATE_INTEGRAL, STATE_PREV_ERROR, pid_kernel
from hiro_msgs_py.joints import NUM_JOINTS

PAPER_KP: Final[float] = 0.5
"""Paper's proportional gain (the ``paper_si`` preset: duty per radian)."""
PAPER_KI: Final[float] = 0.1
"""Paper's integral gain (the ``paper_si`` preset: duty per radian-second)."""

GainLike = float | Sequence[float]


def broadcast_gain(value: GainLike, name: str, n: int = NUM_JOINTS) -> np.ndarray:
    """A scalar, a 1-element or an ``n``-element sequence -> ``(n,)`` float64, finite and >= 0."""
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64)).reshape(-1)
    if arr.shape[0] == 1:
        arr = np.full(n, arr[0])
    if arr.shape[0] != n:
        raise ConfigError(f"{name} must have 1 or {n} values, got {arr.shape[0]}: {arr.tolist()}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError(f"{name} must be finite and >= 0, got {arr.tolist()}")
    return arr


def _default(index: int) -> Any:
    from hiro_driver.pid_presets import load_preset

    return load_preset().si_gains()[index]


@dataclass(frozen=True)
class PidConfig:
    """Gains and limits of the 15 joint PIDs, in the kernel's units (rad, duty, s).

    Gains are a scalar (all joints) or 15 values in canonical joint order.  The defaults are
    the driver's default preset (``pid_presets.DEFAULT_PRESET``, converted to these units).
    """

    kp: GainLike = field(default_factory=lambda: _default(0))
    ki: GainLike = field(default_factory=lambda: _default(1))
    kd: GainLike = field(default_factory=lambda: _default(2))
    max_duty: float = 1.0
    integral_limit: float = field(default_factory=lambda: _default(3))

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            broadcast_gain(getattr(self, name), name)
        if not (0.0 < self.max_duty <= 1.0):
            raise ConfigError(f"max_duty must be in (0, 1], got {self.max_duty}")
        if not (np.isfinite(self.integral_limit) and self.integral_limit >= 0.0):
            raise ConfigError(f"integral_limit must be finite and >= 0, got {self.integral_limit}")

    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(kp, ki, kd)`` each ``(15,)`` float64."""
        return (broadcast_gain(self.kp, "kp"), broadcast_gain(self.ki, "ki"), broadcast_gain(self.kd, "kd"))


class JointPid:
    """15 independent PIDs, updated together.  Not thread-safe (one owner calls ``update``).

    The gains (``kp``, ``ki``, ``kd``) and ``config`` are fixed at construction.  The
    arithmetic is ``pid_kernel``; ``gains_block`` and ``state_block`` are its operands
    (``integral`` is a view of the state), so a fused caller (the simulator's tick) can run the
    same kernel on the same state.
    """

    def __init__(self, config: PidConfig | None = None, n: int = NUM_JOINTS) -> None:
        self.config = config or PidConfig()
        self.n = n
        self.kp = broadcast_gain(self.config.kp, "kp", n)
        self.ki = broadcast_gain(self.config.ki, "ki", n)
        self.kd = broadcast_gain(self.config.kd, "kd", n)
        with np.errstate(divide="ignore", invalid="ignore"):
            i_max = np.where(self.ki > 0, self.config.integral_limit / self.ki, 0.0)
        self.gains_block = np.ascontiguousarray(np.stack([self.kp, self.ki, self.kd, i_max]))
        self.state_block = np.zeros((2, n))  # kernels.STATE_* rows
        self.state_block[STATE_PREV_ERROR] = np.nan  # NaN: no previous sample (after a reset)
        self.integral = self.state_block[STATE_INTEGRAL]  # rad s (a view of the state)
        self.max_duty = float(self.config.max_duty)

    def reset(self, mask: npt.ArrayLike | None = None) -> None:
        """Clear integral and derivative memory of all joints, or of those where ``mask``."""
        if mask is None:
            self.state_block[STATE_INTEGRAL] = 0.0
            self.state_block[STATE_PREV_ERROR] = np.nan
            return
        m = np.asarray(mask, dtype=bool)
        self.state_block[STATE_INTEGRAL, m] = 0.0
        self.state_block[STATE_PREV_ERROR, m] = np.nan

    def update(self, measured: npt.ArrayLike, desired: npt.ArrayLike, dt: float) -> np.ndarray:
        """One control step.  ``measured``/``desired``: ``(15,)`` rad; ``dt`` > 0 in s.

        Returns a new ``(15,)`` duty array in ``[-max_duty, max_duty]``, always finite: a joint
        whose measurement or target is not finite gets 0 and its memory is reset.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0, got {dt}")
        n = self.n
        q_m = np.ascontiguousarray(measured, dtype=np.float64).reshape(n)
        q_d = np.ascontiguousarray(desired, dtype=np.float64).reshape(n)
        out = np.empty(n)
        pid_kernel(q_m, q_d, float(dt), self.max_duty, self.gains_block, self.state_block, out)
        return out
