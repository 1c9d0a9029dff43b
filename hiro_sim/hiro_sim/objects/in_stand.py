"""Thin objects that stand upright in a fixed stand (pure): a key in a key block, tongs in a
utensil holder (paper Fig. 9).  A person picks them up by pinching the part above the stand;
lying flat on the table they would be out of reach of a hand lowered on the rail.

Body frame: origin at the object's bottom end, z up; the flat faces are normal to world y
(toward the palm).  The stand is two fixed plates either side of the object's foot (world y),
``stand_height`` tall, with ``slot_clearance`` of play, so the object stays upright until it
is lifted out.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

from hiro_sim.mjcf import Attrs, Vec3, sub
from hiro_sim.objects.base import FreeObject, ObjectSpec, free_body

Part = tuple[str, tuple[float, float, float], tuple[float, float, float]]
"""One box of the object: name suffix, half sizes (x, y, z) and centre in the body frame, m."""

STAND_RGBA: Final[tuple[float, float, float, float]] = (0.35, 0.35, 0.38, 1.0)


@dataclass(frozen=True)
class InStand(FreeObject):
    """An upright object made of box ``parts`` standing in a fixed stand.

    ``stand_height``: how deep the foot sits in the stand, m; ``slot_clearance``: play on each
    side of the foot, m; ``stand_thickness``: each plate's thickness (world y), m."""

    parts: tuple[Part, ...]
    stand_height: float = 0.015
    slot_clearance: float = 0.0005
    stand_thickness: float = 0.006

    def _extent(self, axis: int) -> tuple[float, float]:
        lo = min(c[axis] - h[axis] for _, h, c in self.parts)
        hi = max(c[axis] + h[axis] for _, h, c in self.parts)
        return lo, hi

    @property
    def height(self) -> float:
        lo, hi = self._extent(2)
        return hi - lo

    @property
    def reach(self) -> float:
        lo, hi = self._extent(1)
        return (hi - lo) / 2.0 + self.stand_thickness

    @property
    def rest_z(self) -> float:
        return -self._extent(2)[0]

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        body = free_body(world, obj, pos)
        volume = sum(h[0] * h[1] * h[2] for _, h, _c in self.parts)
        for name, half, centre in self.parts:
            sub(
                body,
                "geom",
                name=f"{obj.name}_{name}",
                type="box",
                size=half,
                pos=centre,
                mass=obj.mass * half[0] * half[1] * half[2] / volume,
                rgba=obj.rgba,
                **geom_common,
            )
        # The stand: fixed plates either side of the foot (world y), as wide as the foot.
        foot = min(self.parts, key=lambda p: p[2][2] - p[1][2])
        fx, fy = foot[1][0] + 0.004, foot[1][1]
        hz = self.stand_height / 2.0
        x0, y0, z0 = pos
        base_z = z0 - self.rest_z
        for side in (-1.0, 1.0):
            y = y0 + side * (fy + self.slot_clearance + self.stand_thickness / 2.0)
            sub(
                world,
                "geom",
                name=f"{obj.name}_stand_{'near' if side < 0 else 'far'}",
                type="box",
                size=(fx, self.stand_thickness / 2.0, hz),
                pos=(x0, y, base_z + hz),
                rgba=STAND_RGBA,
                **{k: v for k, v in geom_common.items()},
            )


def key_parts(
    blade_len: float = 0.035, blade_half_w: float = 0.0045, bow_half: float = 0.012, t: float = 0.001
) -> tuple[Part, ...]:
    """A house key (blade down in the stand, bow up): blade ``blade_len`` long, ``2*blade_half_w``
    wide, a square bow of ``2*bow_half``, ``2*t`` thick, m."""
    return (
        ("blade", (blade_half_w, t, blade_len / 2.0), (0.0, 0.0, blade_len / 2.0)),
        ("bow", (bow_half, t, bow_half), (0.0, 0.0, blade_len + bow_half)),
    )


def tongs_parts(
    length: float = 0.11, arm_half_w: float = 0.006, spread: float = 0.012, t: float = 0.0015
) -> tuple[Part, ...]:
    """Sugar tongs standing on their hinge end: two arms ``length`` long, ``2*arm_half_w`` wide,
    ``2*t`` thick, ``spread`` apart at the open end (world x), joined by the hinge block."""
    half = length / 2.0
    return (
        ("hinge", (spread / 2.0 + arm_half_w, t, 0.006), (0.0, 0.0, 0.006)),
        ("arm_a", (arm_half_w, t, half), (-spread / 2.0, 0.0, 0.012 + half)),
        ("arm_b", (arm_half_w, t, half), (spread / 2.0, 0.0, 0.012 + half)),
    )


__all__ = ["STAND_RGBA", "InStand", "Part", "key_parts", "tongs_parts"]
