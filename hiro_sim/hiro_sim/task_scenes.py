"""The paper's set-up and objects as data (pure): table, rail, and one object per task.

The model builder turns these specs into MJCF; the simulation uses them to randomise the
object's pose at each reset and to build the task's success detector.  World frame: z up,
metres; the table top is at ``TABLE_TOP_Z``; the rail carries the hand vertically above the
table centre.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np
from hiro_msgs_py.tasks import APPROACH_HEIGHT_M, TASK_DESCRIPTIONS

from hiro_sim.errors import TaskError
from hiro_sim.success import JointAngleDetector, LiftDetector, RotationDetector, SuccessDetector

TABLE_TOP_Z: Final[float] = 0.40
"""Height of the table top above the floor, metres."""

TABLE_HALF_SIZE: Final[tuple[float, float, float]] = (0.30, 0.30, 0.02)

RAIL_TRAVEL_M: Final[float] = 0.450
"""Valid travel of the linear guide (paper, Fig. 10a)."""

RAIL_MAX_SPEED_MPS: Final[float] = 0.05
"""How fast the stepper-driven carriage follows a new target (trapezoid-free, constant speed)."""

CLOSE_START_HEIGHT_M: Final[float] = 0.010
"""foam_rotate starts 'in close proximity' to the foam: fingertips 10 mm above its top."""

Shape = Literal["box", "cylinder", "sphere", "faucet", "mug"]


@dataclass(frozen=True)
class ObjectSpec:
    """One task object.

    ``size``: MuJoCo geom size (box: half extents; cylinder: radius, half height; sphere:
    radius; faucet: handle lever half length, lever half width, base radius, base half
    height).  ``offset_xy``: nominal centre relative to the hand's grasp point on the table,
    metres; ``yaw``: nominal yaw about +z, radians.  ``jitter_xy`` / ``jitter_yaw``:
    half-widths of the uniform pose randomisation.
    ``solref``: MuJoCo (timeconst, dampratio) of the object's contacts (softer for foam and
    the tennis ball).
    """

    name: str
    shape: Shape
    size: tuple[float, ...]
    mass: float
    rgba: tuple[float, float, float, float]
    friction: float = 1.0
    solref: tuple[float, float] = (0.004, 1.0)
    offset_xy: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    jitter_xy: float = 0.010
    jitter_yaw: float = math.radians(10.0)

    @property
    def height(self) -> float:
        """Height of the object's top above the table, metres."""
        if self.shape == "box":
            return 2 * self.size[2]
        if self.shape in ("cylinder", "mug"):
            return 2 * self.size[1]
        if self.shape == "sphere":
            return 2 * self.size[0]
        return 2 * self.size[3] + FAUCET_HANDLE_HEIGHT


FAUCET_HANDLE_HEIGHT: Final[float] = 0.03
"""Height of the faucet's cross handle above its base, metres."""

FAUCET_DAMPING: Final[float] = 0.02
FAUCET_FRICTIONLOSS: Final[float] = 0.01
"""Hinge damping (N*m*s/rad) and dry friction (N*m) of the faucet handle."""


@dataclass(frozen=True)
class TaskSpec:
    """A simulator task: its object, where the hand starts, and its success detector."""

    name: str
    description: str
    obj: ObjectSpec
    start_height: float
    detector: Callable[[], SuccessDetector] = field(compare=False)


FOAM = ObjectSpec("foam", "box", (0.040, 0.025, 0.025), 0.030, (0.93, 0.85, 0.55, 1.0),
                  friction=1.2, solref=(0.02, 1.0), jitter_yaw=math.radians(15.0))
CUP = ObjectSpec("cup", "mug", (0.030, 0.040, 0.002, 0.020), 0.080, (0.95, 0.95, 0.92, 1.0),
                 friction=1.0, offset_xy=(0.002, -0.003), yaw=0.30, jitter_xy=0.0015,
                 jitter_yaw=0.03)
"""A mug with a thin (4 mm, wire-like) handle bar: the curled fingers' hook between the
proximal and distal phalanges (thick links: ~3.5 mm of room) holds a 4 mm bar, not an 8 mm
one.  Placed 2 mm toward the fingertips and 3 mm toward the palm of the grasp point, so the bar
sits inside that hook when the PIPs curl instead of in the distal phalanges' sweep (which
pushed an 8 mm bar off the fingertips)."""
WIRE_BALL = ObjectSpec("wire_ball", "sphere", (0.040,), 0.030, (0.6, 0.6, 0.65, 1.0), friction=1.0)
TENNIS_BALL = ObjectSpec("tennis_ball", "sphere", (0.0335,), 0.058, (0.80, 0.95, 0.20, 1.0),
                         friction=1.0, solref=(0.01, 0.8))
BOTTLE = ObjectSpec("bottle", "cylinder", (0.045, 0.110), 3.0, (0.55, 0.75, 0.95, 0.8), friction=1.2)
FAUCET = ObjectSpec("faucet", "faucet", (0.040, 0.008, 0.025, 0.040), 0.10, (0.75, 0.75, 0.78, 1.0),
                    friction=1.2, jitter_yaw=math.radians(20.0))

TASKS: Final[dict[str, TaskSpec]] = {
    spec.name: spec
    for spec in (
        TaskSpec("foam_grasp", TASK_DESCRIPTIONS["foam_grasp"], FOAM, APPROACH_HEIGHT_M, LiftDetector),
        TaskSpec("cup", TASK_DESCRIPTIONS["cup"], CUP, APPROACH_HEIGHT_M, LiftDetector),
        TaskSpec("wire_ball", TASK_DESCRIPTIONS["wire_ball"], WIRE_BALL, APPROACH_HEIGHT_M,
                 LiftDetector),
        TaskSpec("foam_rotate", TASK_DESCRIPTIONS["foam_rotate"], FOAM, CLOSE_START_HEIGHT_M,
                 RotationDetector),
        TaskSpec("faucet", TASK_DESCRIPTIONS["faucet"], FAUCET, APPROACH_HEIGHT_M,
                 JointAngleDetector),
        TaskSpec("tennis_ball", TASK_DESCRIPTIONS["tennis_ball"], TENNIS_BALL, APPROACH_HEIGHT_M,
                 LiftDetector),
        TaskSpec("bottle_lift", TASK_DESCRIPTIONS["bottle_lift"], BOTTLE, APPROACH_HEIGHT_M,
                 LiftDetector),
    )
}
"""Every simulator task by name (the five BC tasks first, in the paper's order)."""


def task_spec(name: str) -> TaskSpec:
    """The TaskSpec of ``name`` or TaskError listing the known tasks."""
    try:
        return TASKS[name]
    except KeyError:
        raise TaskError(f"unknown task {name!r}; known tasks: {sorted(TASKS)}") from None


@dataclass(frozen=True)
class ObjectPose:
    """A randomised object placement: centre offset on the table (metres) and yaw (radians)."""

    dx: float
    dy: float
    yaw: float


def sample_pose(obj: ObjectSpec, seed: int) -> ObjectPose:
    """Draw the object's pose offset for ``seed`` (the same seed gives the same pose)."""
    rng = np.random.default_rng(seed)
    dx, dy = rng.uniform(-obj.jitter_xy, obj.jitter_xy, size=2)
    yaw = rng.uniform(-obj.jitter_yaw, obj.jitter_yaw)
    return ObjectPose(float(dx), float(dy), float(yaw))
