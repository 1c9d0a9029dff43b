"""An ordinary mug (pure): a cylindrical body and a loop handle of a real mug's size; its MJCF.

Sizes of a standard 11 oz (325 ml) ceramic mug (the commonest mug sold, e.g. the blanks used
for printed mugs: 82 mm across, 95 mm tall, 300-350 g): its handle is a D-shaped loop about
10 mm thick that leaves a clear opening ~22 mm deep (handle to body) and ~55 mm tall, room for
two or three adult fingers, attached ~10 mm below the rim and ~15 mm above the foot.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from hiro_msgs_py.validation import require_positive
from hiro_sim.errors import TaskError
from hiro_sim.mjcf import Attrs, Vec3, sub
from hiro_sim.objects.base import FreeObject, ObjectSpec, free_body

MUG_BODY_MASS_FRACTION = 0.85
"""Share of the mug's mass in its body (the rest in the handle): a ceramic handle of
~10 x 15 mm section and ~150 mm length is ~45 g of a ~320 g mug."""

MUG_WALL_SEGMENTS = 16
"""Boxes around the body's wall (the body is hollow: a floor and a wall, open at the top)."""


@dataclass(frozen=True)
class Mug(FreeObject):
    """An upright mug, m.

    ``radius`` / ``half_height``: the body (outer).  ``wall``: its wall and floor thickness.
    ``handle_radius``: half the handle's thickness (its bar and arms are capsules of this
    radius).  ``handle_gap``: the clear depth of the handle's opening, from the bar's inner
    face to the body.  ``handle_opening``: the clear height between the arms.  The handle's
    centre is at the body's mid-height plus ``handle_z``.

    The body origin is the body's axis at its mid-height; the handle sticks out along -y of
    the body frame (toward the palm at yaw 0).  ``grip``: what the hand closes on, "handle"
    (its bar) or "body"."""

    radius: float
    half_height: float
    wall: float
    handle_radius: float
    handle_gap: float
    handle_opening: float
    handle_z: float = 0.0
    grip: str = "handle"

    def __post_init__(self) -> None:
        for name in ("radius", "half_height", "wall", "handle_radius", "handle_gap", "handle_opening"):
            require_positive(f"mug {name}", getattr(self, name), TaskError)
        if self.grip not in ("handle", "body"):
            raise TaskError(f"mug grip must be 'handle' or 'body', got {self.grip!r}")
        if self.wall >= self.radius or self.wall >= self.half_height:
            raise TaskError(f"mug wall must be thinner than the body, got {self}")
        top = self.handle_z + self.handle_opening / 2 + 2 * self.handle_radius
        bottom = self.handle_z - self.handle_opening / 2 - 2 * self.handle_radius
        if top > self.half_height or bottom < -self.half_height:
            raise TaskError(f"mug handle must lie within the body's height, got {self}")

    @property
    def height(self) -> float:
        return 2 * self.half_height

    @property
    def reach(self) -> float:
        return self.handle_radius if self.grip == "handle" else self.radius

    @property
    def grasped_feature(self) -> tuple[float, float]:
        return (0.0, self.bar_y) if self.grip == "handle" else (0.0, 0.0)

    @property
    def rest_z(self) -> float:
        return self.half_height

    @property
    def bar_y(self) -> float:
        """The handle bar's axis from the body's axis (-y), m."""
        return -(self.radius + self.handle_gap + self.handle_radius)

    @property
    def arm_z(self) -> float:
        """The handle arms' axes above / below the handle's centre, m."""
        return self.handle_opening / 2 + self.handle_radius

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        body = free_body(world, obj, pos)
        r, hh, w = self.radius, self.half_height, self.wall
        body_mass = MUG_BODY_MASS_FRACTION * obj.mass
        floor_mass = body_mass * r / (r + 2 * hh)  # by area: floor pi r^2, wall 2 pi r h
        sub(
            body,
            "geom",
            name=f"{obj.name}_floor",
            type="cylinder",
            size=(r, w / 2),
            pos=(0, 0, -hh + w / 2),
            mass=floor_mass,
            rgba=obj.rgba,
            **geom_common,
        )
        n = MUG_WALL_SEGMENTS
        half_w = r * math.tan(math.pi / n)  # the boxes' half width: a closed polygon outside
        for k in range(n):
            a = 2 * math.pi * k / n
            sub(
                body,
                "geom",
                name=f"{obj.name}_wall{k}",
                type="box",
                size=(w / 2, half_w, hh - w / 2),
                pos=(math.cos(a) * (r - w / 2), math.sin(a) * (r - w / 2), w / 2),
                euler=(0, 0, a),
                mass=(body_mass - floor_mass) / n,
                rgba=obj.rgba,
                **geom_common,
            )
        # The handle: a vertical bar and two level arms to the body, capsules (round corners).
        hr, by, zh = self.handle_radius, self.bar_y, self.handle_z
        za = self.arm_z
        handle_mass = obj.mass - body_mass
        wall_y = -(r - w)  # the arms end inside the body's wall
        bar_len, arm_len = 2 * za, wall_y - by
        per_m = handle_mass / (bar_len + 2 * arm_len)
        sub(
            body,
            "geom",
            name=f"{obj.name}_handle",
            type="capsule",
            size=(hr,),
            fromto=(0, by, zh - za, 0, by, zh + za),
            mass=per_m * bar_len,
            rgba=obj.rgba,
            **geom_common,
        )
        for k, z in enumerate((zh - za, zh + za)):
            sub(
                body,
                "geom",
                name=f"{obj.name}_handle_arm{k}",
                type="capsule",
                size=(hr,),
                fromto=(0, by, z, 0, wall_y, z),
                mass=per_m * arm_len,
                rgba=obj.rgba,
                **geom_common,
            )
