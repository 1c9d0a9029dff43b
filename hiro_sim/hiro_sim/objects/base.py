"""What every task object is made of (pure): its material and placement (``ObjectSpec``), the
protocol its geometry follows (``ObjectGeometry``), and the seeded pose randomisation.

World frame: z up, metres; the scene places the object on the table (``scene_layout``).  Each
geometry (``objects.primitives``, ``mug``, ``cage``, ``egg_crate``, ``faucet``) knows its own
sizes, where the fingers close on it, how it rests on the table and the MJCF that models it,
so no other module asks an object what shape it is.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hiro_sim.mjcf import Attrs, AttrValue, Vec3, sub


class ObjectGeometry(Protocol):
    """The shape of a task object, all lengths in metres."""

    @property
    def height(self) -> float:
        """Height of the object's top above the table."""

    @property
    def reach(self) -> float:
        """Half-size toward the palm (world y) of the part the fingers close on."""

    @property
    def rest_z(self) -> float:
        """Height of the object body's origin above the table top when it rests there."""

    @property
    def grasped_feature(self) -> tuple[float, float]:
        """Where the part the fingers close on lies in the body frame (x, y)."""

    @property
    def hinged(self) -> bool:
        """True: a fixed base with a hinged part (joint ``<name>_handle``, base body
        ``<name>_base``); False: one free body (joint ``<name>_free``)."""

    @property
    def tracked_offset(self) -> tuple[float, float, float]:
        """Offset of the tracked body (the one named after the object) from the placement."""

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        """Add the object's bodies to ``world`` (meshes to ``asset``) at ``pos``."""

    def home_qpos(self, pos: tuple[float, float, float], yaw: float) -> list[float]:
        """The object's part of the scene's ``home`` keyframe qpos."""


@dataclass(frozen=True)
class ObjectSpec:
    """One task object.

    ``geometry``: its shape and sizes.  ``offset_xy``: nominal centre of the grasped feature
    relative to the hand's grasp point on the table, metres; ``yaw``: nominal yaw about +z,
    radians.  ``jitter_xy`` / ``jitter_yaw``: half-widths of the uniform pose randomisation.
    ``solref``: MuJoCo (timeconst, dampratio) of the object's contacts (softer for foam and
    the tennis ball).  ``solref_friction``: when given, the (timeconst, dampratio) of the
    friction of its contacts with the fingers (explicit contact pairs), so a soft object's
    grip does not creep at the softness of its surface (None: friction follows ``solref``).
    ``material``: the model's material for its geoms (None: ``rgba``).
    """

    name: str
    geometry: ObjectGeometry
    mass: float
    rgba: tuple[float, float, float, float]
    friction: float = 1.0
    solref: tuple[float, float] = (0.004, 1.0)
    solref_friction: tuple[float, float] | None = None
    material: str | None = None
    offset_xy: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    jitter_xy: float = 0.010
    jitter_yaw: float = math.radians(10.0)

    @property
    def height(self) -> float:
        """Height of the object's top above the table, metres."""
        return self.geometry.height


def geom_common(obj: ObjectSpec) -> dict[str, AttrValue]:
    """The contact attributes every geom of ``obj`` carries."""
    return {"friction": (obj.friction, 0.01, 0.001), "solref": obj.solref, "class_": "world"}


def free_body(world: ET.Element, obj: ObjectSpec, pos: tuple[float, float, float]) -> ET.Element:
    """The object's free body at ``pos``, turned by its nominal yaw."""
    body = sub(world, "body", name=obj.name, pos=pos, euler=(0.0, 0.0, obj.yaw))
    sub(body, "freejoint", name=f"{obj.name}_free")
    return body


class FreeObject:
    """What the objects on one free body share: the tracked body is the placed one, the
    fingers close on its origin (unless a subclass says otherwise), and its keyframe qpos is
    the position and the quaternion of its yaw about +z."""

    hinged = False
    tracked_offset = (0.0, 0.0, 0.0)

    @property
    def grasped_feature(self) -> tuple[float, float]:
        return (0.0, 0.0)

    def home_qpos(self, pos: tuple[float, float, float], yaw: float) -> list[float]:
        return [*pos, math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]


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
