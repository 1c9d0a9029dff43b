"""What a simulator task is (pure): ``TaskSpec`` and the parts each task module fills in.

A task module (``hiro_sim.tasks.<name>``) defines ``TASK = TaskSpec(...)``: its object (the
geometry, material and placement randomisation, which is also its MJCF contribution), where
the hand starts, the rail's timing, the virtual wearer's synergy and manipulation, and its
success detector.  The registry (``hiro_sim.tasks``) collects them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from hiro_msgs_py.joints import JOINT_INDEX, JOINT_STEP_RAD, NUM_JOINTS
from hiro_msgs_py.tasks import CAMERA_RATE_HZ
from hiro_msgs_py.validation import require_positive
from hiro_sim.errors import SimConfigError, TaskError
from hiro_sim.objects import ObjectSpec
from hiro_sim.rig_setup import RAIL_MAX_SPEED_MPS
from hiro_sim.success import SuccessDetector

POLICY_FULL_CURL_S: Final[float] = math.radians(90.0) / (JOINT_STEP_RAD * CAMERA_RATE_HZ)
"""How long a behaviour-cloning policy needs to curl a joint through 90 degrees, s: one
``JOINT_STEP_RAD`` step per camera frame (6 s at 1 degree and 15 Hz)."""


@dataclass(frozen=True)
class RailTiming:
    """Nominal timing of one task's rail profile (``hiro_sim.rail_profile``).

    ``settle_s``, ``dwell_s``, ``hold_s``: phase durations, s.  ``descend_speed`` and
    ``lift_speed``: m/s (<= RAIL_MAX_SPEED_MPS).  ``grasp_gap_m``: the rail target while the
    fingers close, m (the gap between the open hand's lowest point and the table; the scenes
    mount the hand beside the object, so the gap is small for every object).
    ``lift_m``: how far the carriage rises after the dwell (0: no lift).
    """

    settle_s: float = 0.5
    descend_speed: float = 0.035
    grasp_gap_m: float = 0.008
    dwell_s: float = 2.0
    lift_m: float = 0.060
    lift_speed: float = 0.030
    hold_s: float = 3.0

    def __post_init__(self) -> None:
        for name in ("settle_s", "dwell_s", "hold_s", "lift_m", "grasp_gap_m"):
            if not getattr(self, name) >= 0.0:
                raise TaskError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("descend_speed", "lift_speed"):
            value = getattr(self, name)
            if not 0.0 < value <= RAIL_MAX_SPEED_MPS:
                raise TaskError(f"{name} must be in (0, {RAIL_MAX_SPEED_MPS}] m/s, got {value}")


def hand_shape(**fingers: tuple[float, float, float]) -> np.ndarray:
    """A hand shape from per-finger ``(roll, pitch, pip)`` in DEGREES -> ``(15,)`` radians
    (fingers not named stay at 0)."""
    q = np.zeros(NUM_JOINTS)
    for finger, (roll, pitch, pip) in fingers.items():
        base = JOINT_INDEX[f"{finger}_mcp_roll"]
        q[base : base + 3] = np.radians((roll, pitch, pip))
    return q


OPEN_PRESHAPE: Final[dict[str, tuple[float, float, float]]] = dict(
    thumb=(0, 10, 5), index=(0, 5, 5), middle=(0, 5, 5), ring=(0, 5, 5), little=(0, 5, 5)
)
"""The slightly flexed approach pre-shape of the wrapping grasps, ``(roll, pitch, pip)`` deg."""


@dataclass(frozen=True)
class Synergy:
    """A task's grasp in joint space: ``open`` (approach pre-shape) and ``close`` (the grasp the
    wearer closes toward), each ``(15,)`` rad, canonical order."""

    open: np.ndarray
    close: np.ndarray

    def __post_init__(self) -> None:
        for name in ("open", "close"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (NUM_JOINTS,) or not np.all(np.isfinite(arr)):
                raise SimConfigError(f"synergy {name} must be 15 finite angles, got {arr}")


@dataclass(frozen=True)
class Sweep:
    """A task's manipulation: regrasp-and-sweep strokes of some fingers during the dwell.

    Each of ``cycles`` strokes takes ``fingers`` from their grasp pose through ``keyframes``
    (each ``(roll, pitch, pip)`` in DEGREES, the same for every sweeping finger) and back to
    the grasp pose, one minimum-jerk segment per keyframe; the other fingers keep the grasp.
    A stroke that pushes (a lever, the foam's end) and a return that lifts the finger off the
    object or curls it out of the way make a ratchet that turns the object one way.
    ``phase``: the wearer's name for the manipulation phase ("rotating", "unscrewing").
    """

    fingers: tuple[str, ...]
    keyframes: tuple[tuple[float, float, float], ...]
    phase: str
    cycles: int = 3

    def __post_init__(self) -> None:
        if not self.fingers or not self.keyframes or self.cycles < 1 or not self.phase:
            raise SimConfigError(f"a sweep needs fingers, keyframes, a phase name and cycles >= 1, got {self}")
        for f in self.fingers:
            if f"{f}_mcp_roll" not in JOINT_INDEX:
                raise SimConfigError(f"unknown finger {f!r} in {self}")
        for k in self.keyframes:
            if len(k) != 3 or not all(math.isfinite(v) for v in k):
                raise SimConfigError(f"sweep keyframes must be (roll, pitch, pip) degrees, got {k}")


@dataclass(frozen=True)
class TaskSpec:
    """A simulator task.

    ``obj``: its object.  ``start_height``: how far above the object's top the hand starts, m.
    ``detector``: builds a fresh success detector.  ``timing``: the rail's nominal profile.
    ``synergy``: the wearer's grasp.  ``sweep``: the wearer's manipulation during the dwell
    (None: it only grasps and lifts).  ``hook``: the grasp is a hook closed to the joint
    limits whatever is felt (the glove's force limit bounds the squeeze), at a constant speed.
    ``close_s``: how long the wearer takes to close, s (None: ``WearerConfig.close_s``).
    """

    name: str
    description: str
    obj: ObjectSpec
    start_height: float
    detector: Callable[[], SuccessDetector] = field(compare=False)
    timing: RailTiming
    synergy: Synergy = field(compare=False)
    sweep: Sweep | None = None
    hook: bool = False
    close_s: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_height) and self.start_height >= 0):
            raise TaskError(f"task {self.name}: start_height must be finite and >= 0, got {self.start_height}")
        if self.close_s is not None:
            require_positive(f"task {self.name}: close_s", self.close_s, TaskError)


__all__ = ["OPEN_PRESHAPE", "POLICY_FULL_CURL_S", "RailTiming", "Sweep", "Synergy", "TaskSpec", "hand_shape"]
