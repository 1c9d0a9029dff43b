"""A mug with a thin handle bar (pure): its sizes and its MJCF."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

from hiro_sim.mjcf import Attrs, Vec3, sub
from hiro_sim.objects.base import FreeObject, ObjectSpec, free_body

MUG_ARM_Z: Final[float] = 0.9
"""Height of the mug handle's two arms above / below the mug's centre, as a fraction of its
half height: 0.9 puts them (4 mm and 76 mm above the table for the 80 mm mug) outside the
three lower fingers, so the curling fingers close inside the handle and the lower arm catches
the little finger as the rail lifts (lower arms meet the middle finger and can tip the mug
off the hook)."""


@dataclass(frozen=True)
class Mug(FreeObject):
    """An upright mug (``radius``, ``half_height``) whose handle is a vertical bar of
    ``bar_radius`` held ``gap`` off its side by two arms, m.  The body origin is the bar's
    axis (what the fingers grasp); the cup stands beyond it, away from the palm (+y)."""

    radius: float
    half_height: float
    bar_radius: float
    gap: float

    @property
    def height(self) -> float:
        return 2 * self.half_height

    @property
    def reach(self) -> float:
        return self.bar_radius  # the handle bar is what the fingers close on

    @property
    def rest_z(self) -> float:
        return self.half_height

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        body = free_body(world, obj, pos)
        radius, half_h, bar_r, gap = self.radius, self.half_height, self.bar_radius, self.gap
        cy = bar_r + gap + radius
        sub(
            body,
            "geom",
            name=f"{obj.name}_geom",
            type="cylinder",
            size=(radius, half_h),
            pos=(0, cy, 0),
            mass=0.8 * obj.mass,
            rgba=obj.rgba,
            **geom_common,
        )
        sub(
            body,
            "geom",
            name=f"{obj.name}_handle",
            type="capsule",
            size=(bar_r,),
            fromto=(0, 0, -MUG_ARM_Z * half_h, 0, 0, MUG_ARM_Z * half_h),
            mass=0.1 * obj.mass,
            rgba=obj.rgba,
            **geom_common,
        )
        for k, z in enumerate((-MUG_ARM_Z * half_h, MUG_ARM_Z * half_h)):
            sub(
                body,
                "geom",
                name=f"{obj.name}_handle_arm{k}",
                type="box",
                size=(bar_r, (gap + bar_r) / 2 + 0.002, bar_r),
                pos=(0, (gap + bar_r) / 2, z),
                mass=0.05 * obj.mass,
                rgba=obj.rgba,
                **geom_common,
            )
