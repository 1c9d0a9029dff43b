"""A wire ball (pure): meridian circles of wire through the poles of a sphere, and its MJCF."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

import numpy as np

from hiro_sim.mjcf import Attrs, Vec3, sub
from hiro_sim.objects.base import FreeObject, ObjectSpec, free_body

CAGE_SEGMENTS: Final[int] = 24
"""Straight capsules per meridian circle of a wire cage (15 degrees each)."""


@dataclass(frozen=True)
class Cage(FreeObject):
    """A ball of ``radius`` made of ``wires`` meridian circles of wire of ``wire_radius``, m.

    The body origin is on the wire nearest the palm at the equator (what the curled fingers
    hook, like the mug's handle bar); the ball's centre lies ``radius`` beyond it (+y, away
    from the palm).  One meridian lies in the plane facing the palm, so that wire is vertical
    where the fingers close."""

    radius: float
    wire_radius: float
    wires: int

    @property
    def height(self) -> float:
        return 2 * (self.radius + self.wire_radius)

    @property
    def reach(self) -> float:
        return self.wire_radius  # the wire nearest the palm is what the fingers close on

    @property
    def rest_z(self) -> float:
        # The bottom wires (chords of the circles, see add_mjcf) rest on the table.
        return self.radius * math.cos(math.pi / CAGE_SEGMENTS) + self.wire_radius

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        body = free_body(world, obj, pos)
        radius, wire_r, n = self.radius, self.wire_radius, self.wires
        # Vertices half a segment off the poles and the equator: a straight, vertical wire
        # where the fingers close, and a star of level wires at the bottom that the ball
        # rests on.
        centre = np.array([0.0, radius * math.cos(math.pi / CAGE_SEGMENTS), 0.0])
        mass = obj.mass / (n * CAGE_SEGMENTS)
        for k in range(n):
            phi = math.pi / 2 + k * math.pi / n  # meridian plane azimuth (k = 0: x = 0 plane)
            u = np.array([math.cos(phi), math.sin(phi), 0.0])
            for i in range(CAGE_SEGMENTS):
                a0, a1 = (2 * math.pi * (j + 0.5) / CAGE_SEGMENTS for j in (i, i + 1))
                p0 = centre + radius * (math.cos(a0) * u + math.sin(a0) * np.array([0, 0, 1.0]))
                p1 = centre + radius * (math.cos(a1) * u + math.sin(a1) * np.array([0, 0, 1.0]))
                sub(
                    body,
                    "geom",
                    name=f"{obj.name}_wire{k}_{i}",
                    type="capsule",
                    size=(wire_r,),
                    fromto=(*p0, *p1),
                    mass=mass,
                    material="wire",
                    **geom_common,
                )
