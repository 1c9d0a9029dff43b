"""The 28 grasp types of Cini et al. (2019), each with its object and the hand shape a wearer
forms through the glove (pure: numpy and the hand description).

Cini et al. (Science Robotics 2019, "On the choice of grasp type and location when handing
over an object") classify grasps into 28 types in three groups (power, intermediate,
precision), adapted from the GRASP taxonomy of Feix et al. (IEEE THMS 2016, 33 types).  The
figure of the 28 is not in this repository; ``GRASP_TYPES`` takes the Feix names and leaves out
five Feix types that are variants of others here (tripod variation, parallel extension, palmar,
ring, inferior pincer).  Each entry fixes:

* the fingers that take part and the shape the wearer closes toward, per finger
  (MCP roll, MCP pitch, PIP) in degrees;
* the everyday object a person would hold that way (``obj``), and how the wearer forms the
  grasp (``how``);
* the object's primitive for the model: ``sphere``, ``cylinder`` (axis across the fingers,
  palm y), ``disk`` (a cylinder, axis along the palm normal) or ``box``, sized from the hand's
  own kinematics so that it touches the taking-part fingertips (:func:`place_object`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np

from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX, NUM_JOINTS

CONTACT_FRACTION: Final[float] = 0.8
"""The object touches the fingertips at this fraction of the closing shape: the wearer's last
20 % of the closure is the squeeze."""
MIN_RADIUS_M: Final[float] = 0.004
"""Below this radius no object fits the grasp on this hand (the type fails)."""

Category = Literal["power", "intermediate", "precision"]
Primitive = Literal["sphere", "cylinder", "disk", "box"]
Shape = tuple[float, float, float]


@dataclass(frozen=True)
class GraspType:
    """One grasp type: number and name (Feix naming), group, object primitive, the everyday
    object, how the wearer forms it, and the closing shape of the fingers that take part
    (finger -> (roll, pitch, pip) deg)."""

    number: int
    name: str
    category: Category
    primitive: Primitive
    obj: str
    how: str
    shape: dict[str, Shape] = field(default_factory=dict)

    @property
    def fingers(self) -> tuple[str, ...]:
        return tuple(f for f in FINGER_NAMES if f in self.shape)

    def closed(self) -> np.ndarray:
        """``(15,)`` rad: the closing shape (fingers not taking part stay open)."""
        q = np.zeros(NUM_JOINTS)
        for finger, angles in self.shape.items():
            base = JOINT_INDEX[f"{finger}_mcp_roll"]
            q[base : base + 3] = np.radians(angles)
        return q


def _all(fingers: Shape, thumb: Shape, only: Sequence[str] = FINGER_NAMES[1:]) -> dict[str, Shape]:
    return {"thumb": thumb, **{f: fingers for f in only}}


def _spread(thumb: Shape, pitch: float, pip: float, rolls: Sequence[float] = (10, 0, -5, -10)) -> dict[str, Shape]:
    return {"thumb": thumb, **{f: (r, pitch, pip) for f, r in zip(FINGER_NAMES[1:], rolls, strict=True)}}


# The thumb's closing shapes, from its pad-to-pad opposition poses (hiro_kinematics.opposition:
# to the index (19, 5, 90), middle (14, 43, 77), ring (10, 81, 30) deg), scaled back to leave
# room for the object: the wearer closes toward them and the object stops the thumb.
T_INDEX: Final[Shape] = (19.0, 5.0, 90.0)
T_MIDDLE: Final[Shape] = (14.0, 43.0, 77.0)
T_WRAP: Final[Shape] = (10.0, 60.0, 60.0)
T_SIDE: Final[Shape] = (-20.0, 10.0, 40.0)
_FOUR = ("index", "middle", "ring", "little")
_WRAP = "wrap the four fingers round it and close the thumb over them"
_PADS = "hold it between the thumb pad and the finger pads, palm clear"
GRASP_TYPES: Final[tuple[GraspType, ...]] = (
    # ---- power (palm opposition)
    GraspType(1, "large_diameter", "power", "cylinder", "a drinking glass", _WRAP, _all((0, 45, 40), T_WRAP)),
    GraspType(2, "small_diameter", "power", "cylinder", "a broom handle", _WRAP, _all((0, 70, 85), T_WRAP)),
    GraspType(3, "medium_wrap", "power", "cylinder", "a water bottle", _WRAP, _all((0, 60, 60), T_WRAP)),
    GraspType(
        4,
        "adducted_thumb",
        "power",
        "cylinder",
        "a screwdriver handle",
        "wrap the four fingers, the thumb lies along the side of the index",
        _all((0, 60, 70), T_SIDE),
    ),
    GraspType(
        5,
        "light_tool",
        "power",
        "cylinder",
        "a table knife",
        "close the fingers lightly round the handle, thumb on the side",
        _all((0, 65, 75), T_SIDE),
    ),
    GraspType(
        6,
        "index_finger_extension",
        "power",
        "cylinder",
        "a kitchen knife",
        "wrap middle, ring and little, lay the index along the handle",
        {"thumb": T_WRAP, "index": (0, 20, 10), "middle": (0, 65, 75), "ring": (0, 65, 75), "little": (0, 65, 75)},
    ),
    GraspType(
        7,
        "extension_type",
        "power",
        "box",
        "a book held flat",
        "fingers nearly straight under it, the thumb on top",
        _all((0, 40, 10), T_MIDDLE),
    ),
    GraspType(
        8,
        "distal_type",
        "power",
        "sphere",
        "a pair of scissors",
        "hook the fingertips round it, thumb opposed",
        _all((0, 30, 70), T_MIDDLE),
    ),
    GraspType(
        9,
        "power_disk",
        "power",
        "disk",
        "a jar lid",
        "spread the fingers round the rim, palm on the lid",
        _spread(T_WRAP, 45, 40, (15, 5, -5, -15)),
    ),
    GraspType(
        10,
        "power_sphere",
        "power",
        "sphere",
        "a tennis ball",
        "spread the fingers round the ball, palm on it",
        _spread(T_WRAP, 50, 50),
    ),
    GraspType(
        11,
        "sphere_4_finger",
        "power",
        "sphere",
        "an apple",
        "thumb, index, middle and ring round it",
        _all((0, 50, 50), T_MIDDLE, ("index", "middle", "ring")),
    ),
    GraspType(
        12,
        "sphere_3_finger",
        "power",
        "sphere",
        "a golf ball",
        "thumb, index and middle round it",
        _all((0, 50, 50), T_MIDDLE, ("index", "middle")),
    ),
    GraspType(
        13,
        "fixed_hook",
        "power",
        "cylinder",
        "a bag handle",
        "curl the four fingers into a hook, thumb out",
        {f: (0, 30, 90) for f in _FOUR},
    ),
    # ---- intermediate (side opposition)
    GraspType(
        14,
        "lateral",
        "intermediate",
        "box",
        "a key",
        "press the thumb pad on the side of the curled index",
        {"thumb": T_INDEX, "index": (15, 50, 60)},
    ),
    GraspType(
        15,
        "stick",
        "intermediate",
        "cylinder",
        "a cigarette-sized stick",
        "hold it between the thumb and the sides of index and middle",
        {"thumb": T_INDEX, "index": (10, 40, 50), "middle": (0, 40, 50)},
    ),
    GraspType(
        16,
        "adduction_grip",
        "intermediate",
        "disk",
        "a card between two fingers",
        "squeeze it between the sides of index and middle",
        {"index": (-20, 20, 10), "middle": (20, 20, 10)},
    ),
    GraspType(
        17,
        "ventral",
        "intermediate",
        "cylinder",
        "a pen held to point",
        "thumb, index and middle along it",
        {"thumb": T_MIDDLE, "index": (0, 55, 60), "middle": (0, 40, 40)},
    ),
    GraspType(
        18,
        "lateral_tripod",
        "intermediate",
        "cylinder",
        "a matchbox held on its side",
        "thumb and index pads with the side of the middle",
        {"thumb": T_INDEX, "index": (10, 45, 50), "middle": (0, 55, 60)},
    ),
    # ---- precision (pad opposition)
    GraspType(
        19,
        "prismatic_4_finger",
        "precision",
        "cylinder",
        "a rolling pin held at its middle",
        _PADS,
        _all((0, 40, 30), T_MIDDLE),
    ),
    GraspType(
        20,
        "prismatic_3_finger",
        "precision",
        "cylinder",
        "a marker pen",
        _PADS,
        _all((0, 40, 30), T_MIDDLE, ("index", "middle", "ring")),
    ),
    GraspType(
        21,
        "prismatic_2_finger",
        "precision",
        "cylinder",
        "a pencil",
        _PADS,
        _all((0, 40, 30), T_INDEX, ("index", "middle")),
    ),
    GraspType(
        22,
        "palmar_pinch",
        "precision",
        "box",
        "a sugar cube",
        "thumb pad on the index pad",
        {"thumb": T_INDEX, "index": (-10, 70, 80)},
    ),
    GraspType(
        23,
        "tip_pinch",
        "precision",
        "sphere",
        "a bead",
        "thumb tip on the index tip",
        {"thumb": T_INDEX, "index": (-11, 74, 90)},
    ),
    GraspType(
        24,
        "tripod",
        "precision",
        "sphere",
        "a walnut",
        "thumb, index and middle pads round it",
        {"thumb": T_MIDDLE, "index": (-5, 70, 85), "middle": (3, 73, 88)},
    ),
    GraspType(
        25,
        "writing_tripod",
        "precision",
        "cylinder",
        "a pen held to write",
        "thumb and index pads, the pen resting on the middle",
        {"thumb": T_INDEX, "index": (-10, 70, 85), "middle": (0, 55, 70)},
    ),
    GraspType(
        26,
        "quadpod",
        "precision",
        "sphere",
        "a plum",
        "thumb, index, middle and ring pads round it",
        _all((0, 70, 85), T_MIDDLE, ("index", "middle", "ring")),
    ),
    GraspType(
        27,
        "precision_disk",
        "precision",
        "disk",
        "a coaster",
        "spread the pads round the rim, palm clear",
        _spread(T_MIDDLE, 40, 30, (15, 5, -5, -15)),
    ),
    GraspType(
        28,
        "precision_sphere",
        "precision",
        "sphere",
        "a ping-pong ball",
        "spread the pads round it, palm clear",
        _spread(T_MIDDLE, 45, 35),
    ),
)
"""The 28 grasp types (our reconstruction of Cini et al. 2019; see the module docstring)."""


@dataclass(frozen=True)
class ObjectPlacement:
    """Palm-frame centre (m), radius (m) and the primitive; ``feasible`` False when too small."""

    centre: np.ndarray
    radius: float
    primitive: Primitive
    feasible: bool


def _distances(delta: np.ndarray, primitive: Primitive) -> np.ndarray:
    if primitive == "cylinder":  # axis along palm y: distance in the x-z plane
        return np.hypot(delta[:, 0], delta[:, 2])
    if primitive == "disk":  # axis along palm z: distance in the x-y plane
        return np.hypot(delta[:, 0], delta[:, 1])
    return np.linalg.norm(delta, axis=1)


def _gradients(delta: np.ndarray, dist: np.ndarray, primitive: Primitive) -> np.ndarray:
    g = delta / dist[:, None]
    if primitive == "cylinder":
        g[:, 1] = 0.0
    elif primitive == "disk":
        g[:, 2] = 0.0
    return g


def fit_object(
    points: np.ndarray, radii: np.ndarray, primitive: Primitive, palm_z: float | None = None, iterations: int = 400
) -> tuple[np.ndarray, float]:
    """Centre ``(3,)`` and radius of the primitive that touches every contact point (``(K, 3)``
    palm frame, with link ``radii`` (K,)) as equally as possible, by gradient descent on the
    variance of the gaps, pulled weakly toward the points' centroid.  ``palm_z``: the palm's
    underside (power grasps), which the object must touch too."""
    centroid = points.mean(axis=0)
    c = centroid.copy()
    if palm_z is not None:
        c[2] = (centroid[2] + palm_z) / 2.0
    step, reg = 0.2, 0.02
    for _ in range(iterations):
        delta = c - points
        dist = np.maximum(_distances(delta, primitive), 1e-9)
        gaps = dist - radii
        grads = _gradients(delta, dist, primitive)
        if palm_z is not None:
            gaps = np.append(gaps, palm_z - c[2])
            grads = np.vstack([grads, [0.0, 0.0, -1.0]])
        resid = gaps - gaps.mean()
        grad = 2.0 * (resid[:, None] * (grads - grads.mean(axis=0))).mean(axis=0)
        grad += 2.0 * reg * (c - centroid)
        c = c - step * grad
    gaps = _distances(c - points, primitive) - radii
    if palm_z is not None:
        gaps = np.append(gaps, palm_z - c[2])
    return c, float(gaps.min())


def place_object(grasp: GraspType) -> ObjectPlacement:
    """Size and place the grasp's object from FK: at ``CONTACT_FRACTION`` of the closing shape
    the primitive touches every taking-part fingertip (power grasps: also the palm), shrunk by
    1 mm; infeasible under ``MIN_RADIUS_M``."""
    hand = load_hand_model()
    tips = fingertip_positions(hand, CONTACT_FRACTION * grasp.closed())
    idx = [FINGER_NAMES.index(f) for f in grasp.fingers]
    radii = np.array([hand.finger(f).links[-1].radius for f in grasp.fingers])
    palm_z = -hand.palm.size[2] / 2.0 if grasp.category == "power" else None
    centre, radius = fit_object(tips[idx], radii, grasp.primitive, palm_z)
    radius -= 0.001
    return ObjectPlacement(centre, radius, grasp.primitive, radius >= MIN_RADIUS_M)


__all__ = [
    "CONTACT_FRACTION",
    "GRASP_TYPES",
    "MIN_RADIUS_M",
    "GraspType",
    "ObjectPlacement",
    "fit_object",
    "place_object",
]
