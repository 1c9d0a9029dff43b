"""Per-task success detectors (pure, no MuJoCo, no ROS).

Each detector is fed observations of the task object (simulated time and its state, every
``DETECTOR_PERIOD_S``) and answers whether the task's success condition holds: ``update(obs)``
= ``advance(obs)`` (the state) then ``status()`` (success and a detail text).  The simulator's
compiled batches log observations as rows (``hiro_sim.kernels`` ``OBS_*`` columns) and feed
a whole log with ``advance_rows`` (one implementation: ``advance(obs)`` is ``advance_rows`` of
one row), asking for ``status()`` only when someone wants it.  Thresholds are
dataclass fields with documented defaults; ``hiro_sim/README.md`` lists them per task.

* ``LiftDetector`` (foam_grasp, cup, wire_ball, tennis_ball, bottle_lift): the object's
  centre is more than ``lift_m`` above its resting height (so it has left the table) and has
  stayed there for ``hold_s`` seconds without interruption.  Success latches.
* ``RotationDetector`` (foam_rotate): the object's orientation differs from its start
  orientation by more than ``angle_rad`` (any axis) and stays so for ``hold_s`` while it is
  still near its start position (not thrown off the table).  Success latches.
* ``JointAngleDetector`` (faucet): the faucet handle's hinge has turned by more than
  ``angle_rad`` in the unscrewing direction (positive about +z), counted from its angle once
  the hand has come down to it (``baseline_after_s``), so the descent alone never succeeds.
  Success latches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hiro_sim.kernels import OBS_COLUMNS, OBS_HINGE, OBS_POS, OBS_QUAT, OBS_TIME


@dataclass(frozen=True)
class ObjectObservation:
    """What a detector sees of the task object at one instant.

    ``position``: ``(3,)`` world frame, metres; ``quat``: ``(4,)`` (w, x, y, z) world frame;
    ``hinge_angle``: the object's own joint (faucet handle), radians, 0 when it has none.
    """

    time: float
    position: np.ndarray
    quat: np.ndarray
    hinge_angle: float = 0.0


@dataclass(frozen=True)
class DetectorStatus:
    success: bool
    detail: str


def observation_rows(*observations: ObjectObservation) -> np.ndarray:
    """Observations as ``(n, OBS_COLUMNS)`` rows (``hiro_sim.kernels`` ``OBS_*`` columns)."""
    rows = np.zeros((len(observations), OBS_COLUMNS))
    for row, obs in zip(rows, observations, strict=True):
        row[OBS_TIME] = obs.time
        row[OBS_POS : OBS_POS + 3] = obs.position
        row[OBS_QUAT : OBS_QUAT + 4] = obs.quat
        row[OBS_HINGE] = obs.hinge_angle
    return rows


class SuccessDetector(Protocol):
    def reset(self, start: ObjectObservation) -> None: ...

    def advance_rows(self, rows: np.ndarray) -> None:
        """Take observations, oldest first, as ``(n, OBS_COLUMNS)`` rows (the state only;
        cheap: no status text; keeps no reference to ``rows``)."""

    def advance(self, obs: ObjectObservation) -> None:
        """Take one observation: ``advance_rows`` of its row."""

    def status(self) -> DetectorStatus:
        """The status after the last observation."""

    def update(self, obs: ObjectObservation) -> DetectorStatus:
        """``advance(obs)``, then ``status()``."""


class _RowDetector:
    """``advance`` and ``update`` for detectors implementing ``advance_rows`` and ``status``."""

    def advance_rows(self, rows: np.ndarray) -> None:
        raise NotImplementedError

    def status(self) -> DetectorStatus:
        raise NotImplementedError

    def advance(self, obs: ObjectObservation) -> None:
        self.advance_rows(observation_rows(obs))

    def update(self, obs: ObjectObservation) -> DetectorStatus:
        self.advance(obs)
        return self.status()


def _held_since(since: float | None, holding: bool, t: float, hold_s: float) -> tuple[float | None, bool]:
    """A condition's hold timer at time ``t``: (the time it has held since, or None when it
    does not hold; whether it has now held for ``hold_s``)."""
    if not holding:
        return None, False
    if since is None:
        since = t
    return since, t - since >= hold_s


@dataclass
class LiftDetector(_RowDetector):
    """Object lifted by more than ``lift_m`` and held for ``hold_s`` seconds."""

    lift_m: float = 0.020
    hold_s: float = 2.0
    _rest_z: float = field(default=math.nan, init=False)
    _above_since: float | None = field(default=None, init=False)
    _done: bool = field(default=False, init=False)
    _max_lift: float = field(default=0.0, init=False)
    _longest_hold: float = field(default=0.0, init=False)
    _lift: float = field(default=0.0, init=False)
    _held: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        if not self.lift_m > 0 or not self.hold_s >= 0:
            raise ValueError(f"lift_m must be > 0 and hold_s >= 0, got {self.lift_m}, {self.hold_s}")

    def reset(self, start: ObjectObservation) -> None:
        self._rest_z = float(start.position[2])
        self._above_since, self._done, self._max_lift, self._longest_hold = None, False, 0.0, 0.0
        self._lift, self._held = 0.0, 0.0

    def advance_rows(self, rows: np.ndarray) -> None:
        lifts = (rows[:, OBS_POS + 2] - self._rest_z).tolist()
        for t, lift in zip(rows[:, OBS_TIME].tolist(), lifts, strict=True):
            self._lift = lift
            self._max_lift = max(self._max_lift, lift)
            self._above_since, reached = _held_since(self._above_since, lift > self.lift_m, t, self.hold_s)
            self._done = self._done or reached
            self._held = held = 0.0 if self._above_since is None else t - self._above_since
            self._longest_hold = max(self._longest_hold, held)

    def status(self) -> DetectorStatus:
        # Success latches; the detail says so when the object was dropped afterwards.
        held = self._held
        longest = f", longest {self._longest_hold:.2f}" if self._longest_hold > held else ""
        return DetectorStatus(
            self._done,
            f"lift {self._lift * 1e3:.1f} mm (max {self._max_lift * 1e3:.1f}, need > "
            f"{self.lift_m * 1e3:.0f}), held {held:.2f} s{longest} (need {self.hold_s:.1f})",
        )


@dataclass
class RotationDetector(_RowDetector):
    """Object turned by more than ``angle_rad`` and kept turned for ``hold_s`` seconds, still
    within ``max_shift_m`` of its start (a block swung by a finger that springs back when the
    finger lets go is not rotated)."""

    angle_rad: float = math.radians(30.0)
    max_shift_m: float = 0.10
    hold_s: float = 1.0
    _start_quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0, 0, 0]), init=False)
    _start_pos: np.ndarray = field(default_factory=lambda: np.zeros(3), init=False)
    _turned_since: float | None = field(default=None, init=False)
    _max_angle: float = field(default=0.0, init=False)
    _done: bool = field(default=False, init=False)
    _angle: float = field(default=0.0, init=False)
    _shift: float = field(default=0.0, init=False)
    _held: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        if not 0 < self.angle_rad < math.pi or not self.hold_s >= 0:
            raise ValueError(f"angle_rad must be in (0, pi) and hold_s >= 0, got {self.angle_rad}, {self.hold_s}")

    def reset(self, start: ObjectObservation) -> None:
        self._start_quat = np.asarray(start.quat, dtype=float).copy()
        self._start_pos = np.asarray(start.position, dtype=float).copy()
        self._turned_since, self._max_angle, self._done = None, 0.0, False
        self._angle, self._shift, self._held = 0.0, 0.0, 0.0

    def advance_rows(self, rows: np.ndarray) -> None:
        # Element-wise IEEE operations only (no reductions, whose summation order could depend
        # on the number of rows): every row gives the same numbers alone or in a block.
        q, s = rows[:, OBS_QUAT : OBS_QUAT + 4], self._start_quat
        dot = q[:, 0] * s[0] + q[:, 1] * s[1] + q[:, 2] * s[2] + q[:, 3] * s[3]
        norm = np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
        s_norm = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + s[3] * s[3])
        cosines = np.abs(dot / (norm * s_norm)).tolist()
        d = rows[:, OBS_POS : OBS_POS + 3] - self._start_pos
        shifts = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]).tolist()
        for t, cosine, shift in zip(rows[:, OBS_TIME].tolist(), cosines, shifts, strict=True):
            angle = 2.0 * math.acos(min(1.0, cosine))
            self._angle, self._shift = angle, shift
            self._max_angle = max(self._max_angle, angle)
            self._turned_since, reached = _held_since(
                self._turned_since, angle > self.angle_rad and shift < self.max_shift_m, t, self.hold_s
            )
            self._done = self._done or reached
            self._held = 0.0 if self._turned_since is None else t - self._turned_since

    def status(self) -> DetectorStatus:
        return DetectorStatus(
            self._done,
            f"rotated {math.degrees(self._angle):.1f} deg (max {math.degrees(self._max_angle):.1f}, "
            f"need > {math.degrees(self.angle_rad):.0f} for {self.hold_s:.1f} s, held "
            f"{self._held:.2f} s), moved {self._shift * 1e3:.0f} mm (limit {self.max_shift_m * 1e3:.0f})",
        )


@dataclass
class JointAngleDetector(_RowDetector):
    """The object's hinge turned by the hand by more than ``angle_rad`` (positive direction).

    The turn is measured from the hinge angle ``baseline_after_s`` seconds after the reset
    (the faucet's: when the rail has brought the hand down to the handle, see
    ``hiro_sim.tasks.faucet``), so whatever the descent does to the handle does not count: only the
    fingers' manipulation at the grasp height does.  Success latches.
    """

    angle_rad: float = math.radians(45.0)
    baseline_after_s: float = 0.0
    _t0: float = field(default=0.0, init=False)
    _start: float = field(default=0.0, init=False)
    _baseline: float | None = field(default=None, init=False)
    _done: bool = field(default=False, init=False)
    _moved: float = field(default=0.0, init=False)
    _turned: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        if not self.angle_rad > 0 or not self.baseline_after_s >= 0:
            raise ValueError(
                f"angle_rad must be > 0 and baseline_after_s >= 0, got {self.angle_rad}, {self.baseline_after_s}"
            )

    def reset(self, start: ObjectObservation) -> None:
        self._t0, self._start = float(start.time), float(start.hinge_angle)
        self._baseline = self._start if self.baseline_after_s == 0 else None
        self._done, self._moved, self._turned = False, 0.0, 0.0

    def advance_rows(self, rows: np.ndarray) -> None:
        for t, hinge in zip(rows[:, OBS_TIME].tolist(), rows[:, OBS_HINGE].tolist(), strict=True):
            if self._baseline is None:
                if t - self._t0 < self.baseline_after_s:
                    self._moved = hinge - self._start
                    continue
                self._baseline = hinge
            self._turned = hinge - self._baseline
            if self._turned > self.angle_rad:
                self._done = True

    def status(self) -> DetectorStatus:
        if self._baseline is None:
            return DetectorStatus(
                False, f"hand arriving (handle moved {math.degrees(self._moved):.1f} deg, not counted)"
            )
        return DetectorStatus(
            self._done,
            f"handle turned {math.degrees(self._turned):.1f} deg by the hand "
            f"(need > {math.degrees(self.angle_rad):.0f})",
        )
