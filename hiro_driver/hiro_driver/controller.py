"""The hand controller shared by the driver node and the simulator node (pure).

It owns the operating mode, the position targets, the raw duties and the host watchdog, and
turns measured joint positions into the 15 duties to apply::

    ctrl = HandController(ControllerConfig(), default_limits())
    ctrl.set_mode(Mode.POSITION, now, measured)          # targets start at the measured pose
    ctrl.set_joint_targets(q_targets, now)               # (15,) rad, NaN = keep that joint
    ctrl.step(steps, now)                                # (15,) bool, +1 deg each, clamped
    duties = ctrl.update(now, measured)                  # (15,) duty in [-max_duty, max_duty]

Modes (the constants of ``hiro_interfaces/srv/SetMode``):

* ``DISARMED`` -- the start-up state; duties 0.
* ``TEACH``    -- motors off so the wearer moves the hand; duties 0, state keeps streaming.
* ``POSITION`` -- the PID (``hiro_driver.pid``) drives each joint to its target.
* ``PWM``      -- raw duties from ``set_pwm``.

Host watchdog: in POSITION or PWM, when no command arrived for ``command_timeout_s`` the
configured action applies (``hold``: keep the last target / duty; ``zero``: duties 0) until the
next command.  Every rejected command raises ``CommandRejected`` and is counted by reason.
All times are seconds on one monotonic clock chosen by the caller (wall or simulated).
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt

from hiro_driver.errors import CommandRejected, ConfigError
from hiro_driver.kernels import ACTION_PID, ACTION_PWM, ACTION_ZERO, controller_output, warm_up
from hiro_driver.limits import JointLimits
from hiro_driver.pid import JointPid, PidConfig
from hiro_msgs_py.joints import JOINT_NAMES, JOINT_STEP_RAD, NUM_JOINTS
from hiro_msgs_py.validation import require_positive


class Mode(enum.IntEnum):
    """Operating modes; values equal ``hiro_interfaces/srv/SetMode.MODE_*``."""

    DISARMED = 0
    TEACH = 1
    POSITION = 2
    PWM = 3


WATCHDOG_ACTIONS: Final[tuple[str, ...]] = ("hold", "zero")


@dataclass(frozen=True)
class ControllerConfig:
    """Controller settings.  ``max_duty`` bounds every duty the controller returns."""

    pid: PidConfig = field(default_factory=PidConfig)
    max_duty: float = 1.0
    command_timeout_s: float = 0.05
    position_watchdog_action: str = "hold"
    pwm_watchdog_action: str = "zero"

    def __post_init__(self) -> None:
        if not (0.0 < self.max_duty <= 1.0):
            raise ConfigError(f"max_duty must be in (0, 1], got {self.max_duty}")
        require_positive("command_timeout_s", self.command_timeout_s, ConfigError)
        for name in ("position_watchdog_action", "pwm_watchdog_action"):
            if getattr(self, name) not in WATCHDOG_ACTIONS:
                raise ConfigError(f"{name} must be one of {WATCHDOG_ACTIONS}, got {getattr(self, name)!r}")


class ControlBuffers(NamedTuple):
    """What one compiled control period reads and writes of a ``HandController`` (its own
    arrays, not copies: ``HandController.batch_buffers``).  Angles rad, duties in [-1, 1]."""

    targets: np.ndarray
    """``(15,)`` the POSITION targets (read)."""
    pwm: np.ndarray
    """``(15,)`` the PWM duties (read)."""
    gains: np.ndarray
    """``(4, 15)`` the PID's gains (``kernels.GAIN_*`` rows; read)."""
    pid_state: np.ndarray
    """``(2, 15)`` the PID's integral and previous error (``kernels.STATE_*`` rows; updated)."""
    last_measured: np.ndarray
    """``(15,)`` the last reading the controller saw (written)."""
    pid_max_duty: float
    """The PID's output bound."""
    max_duty: float
    """The bound of every duty the controller gives."""
    last_command: float
    """Time of the last accepted command or mode switch, s."""
    command_timeout: float
    """The watchdog's timeout, s."""


def _as_joint_vector(values: npt.ArrayLike, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (NUM_JOINTS,):
        raise CommandRejected("wrong_shape", f"{what} must have shape ({NUM_JOINTS},), got {arr.shape}")
    return arr


class HandController:
    """Mode state machine + targets + watchdog + PID.  One thread calls it (or lock outside)."""

    def __init__(self, config: ControllerConfig, limits: JointLimits) -> None:
        self.config = config
        self.limits = limits
        pid_cfg = config.pid
        if pid_cfg.max_duty > config.max_duty:
            pid_cfg = PidConfig(pid_cfg.kp, pid_cfg.ki, pid_cfg.kd, config.max_duty, pid_cfg.integral_limit)
        self.pid = JointPid(pid_cfg)
        self.mode = Mode.DISARMED
        self.targets = np.full(NUM_JOINTS, np.nan)  # rad, POSITION mode
        self.pwm = np.zeros(NUM_JOINTS)  # duty, PWM mode
        self.rejected: Counter[str] = Counter()
        self.watchdog_trips = 0
        self.watchdog_active = False
        self.mode_reason = "start-up"
        self._last_command = -math.inf
        self._last_update: float | None = None
        self._last_measured = np.full(NUM_JOINTS, np.nan)
        self.max_duty = float(config.max_duty)
        warm_up()  # the kernels are loaded before the first control period needs them

    # ---------------------------------------------------------------- mode
    def set_mode(self, mode: int, now: float, measured: npt.ArrayLike | None = None, reason: str = "requested") -> None:
        """Switch mode.  POSITION needs a finite measurement (targets start there, clipped)."""
        try:
            new = Mode(int(mode))
        except ValueError:
            self.rejected["bad_mode"] += 1
            raise CommandRejected(
                "bad_mode", f"unknown mode {mode}; expected one of {[f'{m.value}={m.name}' for m in Mode]}"
            ) from None
        if new is Mode.POSITION:
            q = self._last_measured if measured is None else np.asarray(measured, dtype=float)
            if q.shape != (NUM_JOINTS,) or not np.all(np.isfinite(q)):
                self.rejected["no_state"] += 1
                raise CommandRejected("no_state", "cannot enter POSITION: no complete, finite joint measurement yet")
            self.targets = self.limits.clip(q)
            self.pid.reset()
        self.pwm = np.zeros(NUM_JOINTS)
        self.mode = new
        self.mode_reason = reason
        self._last_command = now
        self.watchdog_active = False
        self._last_update = None

    def force_disarm(self, now: float, reason: str) -> None:
        """Go DISARMED because of a fault (link loss, board reset); never raises."""
        self.set_mode(Mode.DISARMED, now, reason=reason)

    # ------------------------------------------------------------- commands
    def _require(self, mode: Mode, what: str) -> None:
        if self.mode is not mode:
            self.rejected["wrong_mode"] += 1
            raise CommandRejected("wrong_mode", f"{what} needs mode {mode.name}, the controller is {self.mode.name}")

    def set_joint_targets(self, positions: npt.ArrayLike, now: float, present: npt.ArrayLike | None = None) -> None:
        """New position targets, ``(15,)`` rad.  Joints not ``present`` (or NaN with
        ``present=None``) keep their target.  Non-finite or out-of-limit values, or no joint
        given at all, reject the whole command (nothing changes, the watchdog is not fed)."""
        self._require(Mode.POSITION, "joint_command")
        q = _as_joint_vector(positions, "joint targets")
        given = ~np.isnan(q) if present is None else np.asarray(present, dtype=bool)
        if not given.any():  # would feed the watchdog while commanding nothing
            self.rejected["empty"] += 1
            raise CommandRejected("empty", "joint command names no joint")
        if not np.all(np.isfinite(q[given])):
            self.rejected["non_finite"] += 1
            bad = [JOINT_NAMES[i] for i in np.flatnonzero(given & ~np.isfinite(q))]
            raise CommandRejected("non_finite", f"non-finite targets for {bad}")
        inside = self.limits.contains(np.where(given, q, 0.0)) | ~given
        if not inside.all():
            self.rejected["out_of_range"] += 1
            outside = {JOINT_NAMES[i]: round(float(q[i]), 4) for i in np.flatnonzero(~inside)}
            raise CommandRejected("out_of_range", f"targets outside the joint limits: {outside}")
        self.targets = np.where(given, self.limits.clip(q), self.targets)
        self._command_seen(now)

    def step(self, steps: npt.ArrayLike, now: float) -> None:
        """The BC policy's steps: ``(15,)`` of -1, 0, +1 (bool: true = +1, the binary mode);
        each joint's target moves by that many degrees, clamped into its limits."""
        self._require(Mode.POSITION, "joint_step")
        s = np.asarray(steps)
        if s.shape != (NUM_JOINTS,):
            self.rejected["wrong_shape"] += 1
            raise CommandRejected("wrong_shape", f"steps must have shape ({NUM_JOINTS},), got {s.shape}")
        if not np.isin(s, (-1, 0, 1)).all():
            self.rejected["out_of_range"] += 1
            raise CommandRejected("out_of_range", f"steps must be -1, 0 or +1, got {s.tolist()}")
        moved = self.targets + s.astype(np.float64) * JOINT_STEP_RAD
        self.targets = np.clip(moved, self.limits.lower, self.limits.upper)
        self._command_seen(now)

    def set_pwm(self, duties: npt.ArrayLike, now: float) -> None:
        """Raw duties, ``(15,)`` in ``[-max_duty, max_duty]``; anything else rejects all."""
        self._require(Mode.PWM, "pwm_command")
        d = _as_joint_vector(duties, "duties")
        if not np.all(np.isfinite(d)):
            self.rejected["non_finite"] += 1
            raise CommandRejected("non_finite", f"non-finite duties {d.tolist()}")
        if np.any(np.abs(d) > self.config.max_duty):
            self.rejected["out_of_range"] += 1
            raise CommandRejected("out_of_range", f"duties beyond +-{self.config.max_duty}: {d.tolist()}")
        self.pwm = d.copy()
        self._command_seen(now)

    def _command_seen(self, now: float) -> None:
        self._last_command = now
        self.watchdog_active = False

    # --------------------------------------------------------------- update
    def plan(self, now: float) -> tuple[int, float]:
        """The mode/watchdog half of ``update``: what to output at ``now`` and the PID's dt.

        Returns ``(action, dt)``, ``action`` one of ``kernels.ACTION_*``; does the watchdog's
        bookkeeping (trips, PID reset on ``zero``) exactly once per control period.  The
        arithmetic half is ``kernels.controller_output`` (``update`` runs both; the simulator
        fuses the second into its tick)."""
        dt = 0.0 if self._last_update is None else now - self._last_update
        self._last_update = now
        mode = self.mode
        if mode is Mode.DISARMED or mode is Mode.TEACH:
            return ACTION_ZERO, dt
        timed_out = now - self._last_command > self.config.command_timeout_s
        if timed_out and not self.watchdog_active:
            self.watchdog_trips += 1
            self.watchdog_active = True
        if self.watchdog_active:
            action = self.config.position_watchdog_action if mode is Mode.POSITION else self.config.pwm_watchdog_action
            if action == "zero":
                if mode is Mode.POSITION:
                    self.pid.reset()
                return ACTION_ZERO, dt
        if mode is Mode.PWM:
            return ACTION_PWM, dt
        if dt <= 0.0:
            return ACTION_ZERO, dt  # first step after a switch: no dt yet
        return ACTION_PID, dt

    def steady_plan(self) -> tuple[int, bool]:
        """What ``plan`` returns for the control periods after the one just planned, as long
        as no command or mode switch comes in: ``(action, watch)``.  ``watch``: the watchdog
        is armed and not tripped, so ``plan`` must run again (it trips) at the first period
        with ``now - last_command > command_timeout_s``.  For running many periods in one
        compiled call (the simulator's batch); call right after ``plan``."""
        mode = self.mode
        if mode is Mode.DISARMED or mode is Mode.TEACH:
            return ACTION_ZERO, False
        if self.watchdog_active:
            action = self.config.position_watchdog_action if mode is Mode.POSITION else self.config.pwm_watchdog_action
            if action == "zero":
                return ACTION_ZERO, False  # plan's pid.reset() already ran; it is idempotent
            return (ACTION_PWM if mode is Mode.PWM else ACTION_PID), False
        return (ACTION_PWM if mode is Mode.PWM else ACTION_PID), True

    def batch_buffers(self) -> ControlBuffers:
        """The controller's arrays and bounds for a compiled caller that runs ``update``'s
        arithmetic itself (the simulator's fused tick): valid until the next command or mode
        switch (targets and duties are replaced then), so take them again after one."""
        pid = self.pid
        return ControlBuffers(
            self.targets,
            self.pwm,
            pid.gains_block,
            pid.state_block,
            self._last_measured,
            pid.max_duty,
            self.max_duty,
            self._last_command,
            self.config.command_timeout_s,
        )

    @property
    def last_command_time(self) -> float:
        """Simulated/host time of the last accepted command or mode switch, s."""
        return self._last_command

    def note_planned(self, now: float) -> None:
        """Record that the control periods up to the one at ``now`` were planned (what the
        ``plan`` calls a compiled batch replaced would have left in ``_last_update``)."""
        self._last_update = now

    def update(self, now: float, measured: npt.ArrayLike) -> np.ndarray:
        """Duties to apply now: ``(15,)``, finite, within ``+-max_duty``.  ``measured`` in rad.

        Returns a new array each call (the caller may keep it)."""
        q = np.ascontiguousarray(measured, dtype=np.float64)
        if q.shape != (NUM_JOINTS,):
            q = q.reshape(NUM_JOINTS)
        np.copyto(self._last_measured, q)
        action, dt = self.plan(now)
        out = np.zeros(NUM_JOINTS)
        if action != ACTION_ZERO:
            pid = self.pid
            controller_output(
                action,
                q,
                self.targets,
                self.pwm,
                dt,
                pid.max_duty,
                pid.gains_block,
                pid.state_block,
                self.max_duty,
                out,
            )
        return out
