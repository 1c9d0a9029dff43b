"""The paper's set-up and objects as data (pure): table, rail, and one object per task.

The model builder turns these specs into MJCF; the simulation uses them to randomise the
object's pose at each reset and to build the task's success detector.  World frame: z up,
metres; the table top is at ``TABLE_TOP_Z``; the rail carries the hand vertically above the
table centre.
"""

from __future__ import annotations

import dataclasses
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

Shape = Literal["box", "cylinder", "sphere", "faucet", "mug", "cage", "egg_crate"]


@dataclass(frozen=True)
class ObjectSpec:
    """One task object.

    ``size``: MuJoCo geom size (box: half extents; cylinder: radius, half height; sphere:
    radius; faucet: handle lever half length, lever half width, base radius, base half
    height, hub radius; cage: ball radius, wire radius, number of meridian wires).
    ``offset_xy``: nominal centre relative to the hand's grasp point on the table, metres;
    ``yaw``: nominal yaw about +z, radians.  ``jitter_xy`` / ``jitter_yaw``: half-widths of
    the uniform pose randomisation.
    ``solref``: MuJoCo (timeconst, dampratio) of the object's contacts (softer for foam and
    the tennis ball).  ``solref_friction``: when given, the (timeconst, dampratio) of the
    friction of its contacts with the fingers (explicit contact pairs), so a soft object's
    grip does not creep at the softness of its surface (None: friction follows ``solref``).
    """

    name: str
    shape: Shape
    size: tuple[float, ...]
    mass: float
    rgba: tuple[float, float, float, float]
    friction: float = 1.0
    solref: tuple[float, float] = (0.004, 1.0)
    solref_friction: tuple[float, float] | None = None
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
        if self.shape == "cage":
            return 2 * (self.size[0] + self.size[1])
        if self.shape == "egg_crate":
            return EggCrate(*self.size).height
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


@dataclass(frozen=True)
class EggCrate:
    """The profile of an egg-crate (convoluted) foam piece, metres; the single source of its
    sizes (``ObjectSpec.size`` of an ``egg_crate`` object holds these fields in order).

    A ``length`` x ``height`` base slab ``base`` thick whose one face carries a square grid of
    domed bumps, ``bump_height`` high and ``pitch`` apart, each ``pitch`` across at its foot
    (neighbours meet in the valleys; the profile across a bump is ``h (1 + cos(pi r / R)) / 2``,
    ``R`` = pitch / 2).  The piece is cut along lines of peaks on all four edges (length and
    height are whole numbers of pitches), so its edges carry half bumps (quarter bumps at
    the corners): each edge is a ridge.  Along the hooked end (+x) a ``lip`` of that width is
    the bare base (0: no lip, the end is a ridge too); ``length - lip`` is then the whole
    number of pitches.  It stands on its bottom edge; the curled fingers hook its +x end.
    """

    length: float
    height: float
    base: float
    bump_height: float
    pitch: float
    lip: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) and v > 0 for v in dataclasses.astuple(self)[:5]):
            raise TaskError(f"egg-crate sizes must be finite and > 0, got {self}")
        if not (math.isfinite(self.lip) and 0.0 <= self.lip < self.length):
            raise TaskError(f"egg-crate lip must be in [0, length), got {self}")
        for name, size in (("length - lip", self.length - self.lip), ("height", self.height)):
            n = size / self.pitch
            if abs(n - round(n)) > 1e-6 or round(n) < 1:
                raise TaskError(f"egg-crate {name} must be a whole number (>= 1) of pitches "
                                f"(cut along lines of peaks), got {self}")

    @property
    def columns(self) -> int:
        """Lines of peaks along the length (beyond the lip), both cut ones included."""
        return int(round((self.length - self.lip) / self.pitch)) + 1

    @property
    def rows(self) -> int:
        """Lines of peaks up the height, the cut bottom and top included."""
        return int(round(self.height / self.pitch)) + 1

    @property
    def thickness(self) -> float:
        """Overall thickness, base plus bumps, m."""
        return self.base + self.bump_height

    def bump_centres(self) -> list[tuple[float, float, int, int]]:
        """``(x, z, cut_x, cut_z)`` of every bump's foot centre in the piece's frame (origin
        at the centre of the base slab, +x toward the hooked end, +y the bumpy face), m.
        ``cut_x`` / ``cut_z``: 0 whole; +1 only the half with x (z) >= the centre's (the
        bottom row, the -x end); -1 only the half with x (z) <= it (the top row, the +x end)."""
        out = []
        for c in range(self.columns):
            x = -self.length / 2.0 + c * self.pitch
            cut_x = 1 if c == 0 else (-1 if c == self.columns - 1 else 0)
            for r in range(self.rows):
                cut_z = 1 if r == 0 else (-1 if r == self.rows - 1 else 0)
                out.append((x, -self.height / 2.0 + r * self.pitch, cut_x, cut_z))
        return out


FOAM_CRATE: Final[EggCrate] = EggCrate(length=0.035, height=0.080, base=0.0055,
                                       bump_height=0.012, pitch=0.020, lip=0.015)
"""The foam_grasp piece: 35 mm long (along the fingers) x 80 mm tall, 17.5 mm thick: a 5.5 mm
base with 12 mm bumps on a 20 mm grid (cut along lines of peaks: a ridge of half bumps at its
far end, another where its 15 mm bare lip begins, 5 rows up the height)."""

FOAM = ObjectSpec("foam", "egg_crate", dataclasses.astuple(FOAM_CRATE), 0.020,
                  (0.93, 0.85, 0.55, 1.0), friction=1.2, solref=(0.02, 1.0),
                  solref_friction=(0.004, 1.0), offset_xy=(0.001, -0.0015), jitter_xy=0.005,
                  jitter_yaw=0.05)
"""An egg-crate foam piece (``FOAM_CRATE``; 20 g) standing upright on its bottom edge beside
the palm, flat back toward it, bumps facing away.  Like the mug's handle bar, its lip (the bare
5.5 mm base) lies where the curled fingers' hook between the proximal and distal phalanges
closes: its end 1 mm toward the fingertips of the grasp point (just short of the intermediate
phalanges), 1.5 mm toward the palm; the curled fingertips lie in the valley at the foot of the
ridge where the bumps begin.  Soft contacts (solref 0.02 s, as the foam block had) in the
normal direction; the friction against the fingers uses 0.004 s, the other objects' contact
time constant, because MuJoCo's friction is as soft as its contact, and a 0.02 s friction let
the hooked lip creep out of the hook through its open side (toward the wrist) at ~1 mm/s while
held (the piece dropped 2-4 s after the lift).  Placement jitter +-5 mm, yaw +-0.05 rad
(+-2.9 deg).  A real piece this size weighs ~1-2 g; 20 g makes the lift harder, not easier."""
CUP = ObjectSpec("cup", "mug", (0.030, 0.040, 0.002, 0.020), 0.080, (0.95, 0.95, 0.92, 1.0),
                 friction=1.0, offset_xy=(0.002, -0.003), yaw=0.30, jitter_xy=0.0015,
                 jitter_yaw=0.03)
"""A mug with a thin (4 mm, wire-like) handle bar: the curled fingers' hook between the
proximal and distal phalanges (thick links: ~3.5 mm of room) holds a 4 mm bar, not an 8 mm
one.  Placed 2 mm toward the fingertips and 3 mm toward the palm of the grasp point, so the bar
sits inside that hook when the PIPs curl instead of in the distal phalanges' sweep (which
pushed an 8 mm bar off the fingertips)."""
WIRE_BALL = ObjectSpec("wire_ball", "cage", (0.040, 0.0015, 3), 0.030, (0.6, 0.6, 0.65, 1.0),
                       friction=1.0, offset_xy=(0.002, -0.003), jitter_xy=0.003, jitter_yaw=0.03)
"""An 80 mm wire ball: three meridian circles of 3 mm wire through the poles (60 degrees
apart), one facing the palm.  Its nearest wire is placed like the mug's handle bar, inside
the hook the curled fingers make; the wire's curvature toward the poles keeps it in the hook
as the rail lifts."""
TENNIS_BALL = ObjectSpec("tennis_ball", "sphere", (0.0335,), 0.058, (0.80, 0.95, 0.20, 1.0),
                         friction=1.0, solref=(0.01, 0.8))
BOTTLE = ObjectSpec("bottle", "cylinder", (0.045, 0.110), 3.0, (0.55, 0.75, 0.95, 0.8), friction=1.2)
FAUCET = ObjectSpec("faucet", "faucet", (0.040, 0.008, 0.025, 0.040, 0.005), 0.10,
                    (0.75, 0.75, 0.78, 1.0), friction=1.2, offset_xy=(-0.016, 0.0165),
                    jitter_xy=0.006, jitter_yaw=math.radians(20.0))
"""A cross handle (80 mm across, 16 mm bars) on a 5 mm spindle above an 80 mm body.  Placed
(offset from the grasp point) beside the little finger, ~68 mm from its MCP, clear of the open
hand: the descent does not touch it, and the little finger, at the levers' height, strokes a
lever round from the far side (see ``wearer.TASK_SWEEPS``)."""
FOAM_ROTATE = ObjectSpec("foam", "box", (0.040, 0.025, 0.025), 0.030, (0.93, 0.85, 0.55, 1.0),
                         friction=1.2, solref=(0.02, 1.0), offset_xy=(0.055, -0.005),
                         jitter_xy=0.005, jitter_yaw=math.radians(15.0))
"""The foam for the rotation task: an 80 x 50 x 50 mm block (30 g, soft contacts; the
rotation pushes its end, it has no handle to hook).  The hand starts close to it (paper), so
it stands 55 mm toward the fingertips and 5 mm nearer the palm than the grasp point (its near
end along the fingers, its far end beyond the fingertips, free to swing round), placement
jitter +-5 mm, yaw +-15 deg."""

FAUCET_BASELINE_MARGIN_S: Final[float] = 0.5
"""Extra wait after the slowest descent before the faucet detector takes its reference angle
(covers the wearer node's ``settle_s`` between ``select_task`` and its first rail command)."""


def faucet_detector() -> JointAngleDetector:
    """The faucet's detector: 45 deg in the unscrewing direction, counted from the handle's
    angle when the hand has come down to it (the descent's own nudge does not count)."""
    from hiro_sim.rail_profile import latest_dwell_start  # lazy: rail_profile imports us

    return JointAngleDetector(baseline_after_s=latest_dwell_start("faucet")
                              + FAUCET_BASELINE_MARGIN_S)


TASKS: Final[dict[str, TaskSpec]] = {
    spec.name: spec
    for spec in (
        TaskSpec("foam_grasp", TASK_DESCRIPTIONS["foam_grasp"], FOAM, APPROACH_HEIGHT_M, LiftDetector),
        TaskSpec("cup", TASK_DESCRIPTIONS["cup"], CUP, APPROACH_HEIGHT_M, LiftDetector),
        TaskSpec("wire_ball", TASK_DESCRIPTIONS["wire_ball"], WIRE_BALL, APPROACH_HEIGHT_M,
                 LiftDetector),
        TaskSpec("foam_rotate", TASK_DESCRIPTIONS["foam_rotate"], FOAM_ROTATE, CLOSE_START_HEIGHT_M,
                 RotationDetector),
        TaskSpec("faucet", TASK_DESCRIPTIONS["faucet"], FAUCET, APPROACH_HEIGHT_M,
                 faucet_detector),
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
