"""The per-joint PID of the paper, vectorised over the 15 actuated joints (pure).

The paper (Sec. "Teaching the HIRO Hand ... PID-based Method") writes, per joint ``i``::

    e[i]   = q_m[i] - q_d[i]
    q_r[i] = kp[i] * e[i] + ki * sum_0^t e[i] + kd * (e[i] - pre_e[i]) / dt

with ``kp = 0.5`` and ``ki = 0.1``, ``q_m`` the measured and ``q_d`` the desired angle and
``q_r`` "the PWM output command".

Units and discrete form used here (the paper states neither):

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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
from hiro_msgs_py.joints import NUM_JOINTS

from hiro_driver.errors import ConfigError

try:  # the ufunc behind np.clip, without np.clip's Python wrappers (~3 us per call)
    from numpy._core.umath import clip as clip_ufunc
except ImportError:  # pragma: no cover - other numpy layouts
    clip_ufunc = np.clip

PAPER_KP: Final[float] = 0.5
"""Paper's proportional gain (here: duty per radian)."""
PAPER_KI: Final[float] = 0.1
"""Paper's integral gain (here: duty per radian-second)."""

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


@dataclass(frozen=True)
class PidConfig:
    """Gains and limits of the 15 joint PIDs.

    Gains are a scalar (all joints) or 15 values in canonical joint order.  The defaults are the
    paper's; the driver's installed ``config/driver.yaml`` repeats them and a unit test keeps
    the two equal.
    """

    kp: GainLike = PAPER_KP
    ki: GainLike = PAPER_KI
    kd: GainLike = 0.0
    max_duty: float = 1.0
    integral_limit: float = 0.5

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            broadcast_gain(getattr(self, name), name)
        if not (0.0 < self.max_duty <= 1.0):
            raise ConfigError(f"max_duty must be in (0, 1], got {self.max_duty}")
        if not (np.isfinite(self.integral_limit) and self.integral_limit >= 0.0):
            raise ConfigError(f"integral_limit must be finite and >= 0, got {self.integral_limit}")

    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(kp, ki, kd)`` each ``(15,)`` float64."""
        return (broadcast_gain(self.kp, "kp"), broadcast_gain(self.ki, "ki"),
                broadcast_gain(self.kd, "kd"))


class JointPid:
    """15 independent PIDs, updated together.  Not thread-safe (one owner calls ``update``).

    The gains (``kp``, ``ki``, ``kd``) and ``config`` are fixed at construction.  ``update``
    has a fast path for the common step (every error finite, derivative memory complete, output
    not saturated) that works in preallocated buffers with fused ufuncs; every other step takes
    the general path.  Both give the same duties (the fast path differs at most in the sign of
    a zero).
    """

    def __init__(self, config: PidConfig | None = None, n: int = NUM_JOINTS) -> None:
        self.config = config or PidConfig()
        self.n = n
        self.kp = broadcast_gain(self.config.kp, "kp", n)
        self.ki = broadcast_gain(self.config.ki, "ki", n)
        self.kd = broadcast_gain(self.config.kd, "kd", n)
        self.integral = np.zeros(n)  # rad s
        self._prev_error = np.full(n, np.nan)  # NaN: no previous sample (after a reset)
        self._prev_complete = False  # every entry of _prev_error finite
        with np.errstate(divide="ignore", invalid="ignore"):
            self._i_max = np.where(self.ki > 0, self.config.integral_limit / self.ki, 0.0)
        self._neg_i_max = -self._i_max
        self._max_duty = float(self.config.max_duty)
        # Array operands are cheaper than Python scalars in a ufunc call; negated gains give
        # the duty (-q_r) directly: (-k) * x == -(k * x) exactly.
        self._duty_hi = np.full(n, self._max_duty)
        self._duty_lo = -self._duty_hi
        self._neg_kp, self._neg_ki, self._neg_kd = -self.kp, -self.ki, -self.kd
        self._use_kd = bool(np.any(self.kd != 0.0))
        # Scratch buffers of the fast path; _spare_error swaps with _prev_error every update.
        self._spare_error = np.empty(n)
        self._kp_e = np.empty(n)
        self._trial = np.empty(n)
        self._q_r = np.empty(n)
        self._kd_de = np.empty(n)
        self._abs = np.empty(n)

    def reset(self, mask: npt.ArrayLike | None = None) -> None:
        """Clear integral and derivative memory of all joints, or of those where ``mask``."""
        if mask is None:
            self.integral.fill(0.0)
            self._prev_error.fill(np.nan)
            self._prev_complete = False
            return
        m = np.asarray(mask, dtype=bool)
        self.integral[m] = 0.0
        self._prev_error[m] = np.nan
        if m.any():
            self._prev_complete = False

    def update(self, measured: npt.ArrayLike, desired: npt.ArrayLike, dt: float) -> np.ndarray:
        """One control step.  ``measured``/``desired``: ``(15,)`` rad; ``dt`` > 0 in s.

        Returns ``(15,)`` duty in ``[-max_duty, max_duty]``, always finite: a joint whose
        measurement or target is not finite gets 0 and its memory is reset.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0, got {dt}")
        n = self.n
        q_m = np.asarray(measured, dtype=np.float64)
        if q_m.shape != (n,):
            q_m = q_m.reshape(n)
        q_d = np.asarray(desired, dtype=np.float64)
        if q_d.shape != (n,):
            q_d = q_d.reshape(n)
        if not self._prev_complete:
            return self._update_general(q_m, q_d, dt)
        # Fast path: the general path's arithmetic, term by term in the same order, on the
        # negated terms (duty = -q_r; negation is exact, so the same numbers).
        e = np.subtract(q_m, q_d, self._spare_error)
        if not math.isfinite(np.add.reduce(e)):  # a non-finite error (or a huge one)
            return self._update_general(q_m, q_d, dt)
        kp_e = np.multiply(self._neg_kp, e, self._kp_e)  # -(kp e)
        trial = np.multiply(e, dt, self._trial)
        np.add(self.integral, trial, trial)  # integral + e dt
        duty = np.multiply(self._neg_ki, trial, self._q_r)
        np.add(kp_e, duty, duty)  # -(kp e + ki trial)
        if self._use_kd:
            kd_de = np.subtract(e, self._prev_error, self._kd_de)
            np.divide(kd_de, dt, kd_de)
            np.multiply(self._neg_kd, kd_de, kd_de)
            np.add(duty, kd_de, duty)
        peak = np.maximum.reduce(np.abs(duty, self._abs))
        if not peak <= self._max_duty:  # saturated (winding possible) or overflowed
            return self._update_general(q_m, q_d, dt)
        # Not saturated: no winding, the trial integral is kept (clamped).
        clip_ufunc(trial, self._neg_i_max, self._i_max, self.integral)
        np.multiply(self._neg_ki, self.integral, duty)
        duty = np.add(kp_e, duty)  # a new array: the caller keeps it
        if self._use_kd:
            np.add(duty, self._kd_de, duty)
        clip_ufunc(duty, self._duty_lo, self._duty_hi, duty)
        self._spare_error, self._prev_error = self._prev_error, e
        return duty

    def _update_general(self, q_m: np.ndarray, q_d: np.ndarray, dt: float) -> np.ndarray:
        """``update`` for any input (non-finite values, incomplete memory, saturation)."""
        e = q_m - q_d
        bad = ~np.isfinite(e)
        e = np.where(bad, 0.0, e)
        have_prev = np.isfinite(self._prev_error)
        de = np.where(have_prev, (e - np.where(have_prev, self._prev_error, 0.0)) / dt, 0.0)
        max_duty = self.config.max_duty

        trial_integral = self.integral + e * dt
        q_r = self.kp * e + self.ki * trial_integral + self.kd * de
        duty = -q_r
        # Conditional integration: keep the old integral where the output saturates and the
        # error keeps pushing it further out (d(duty)/d(I) = -ki, so duty and e share sign).
        winding = (np.abs(duty) > max_duty) & (np.sign(duty) == -np.sign(e))
        np.copyto(self.integral, np.clip(np.where(winding, self.integral, trial_integral),
                                         self._neg_i_max, self._i_max))
        q_r = self.kp * e + self.ki * self.integral + self.kd * de
        duty = np.clip(-q_r, -max_duty, max_duty)

        np.copyto(self._prev_error, e)
        self._prev_complete = True
        if bad.any():
            duty[bad] = 0.0
            self.reset(bad)
        return duty
