"""A wire ball (pure): meridian circles of wire through the poles of a sphere and an equator
ring, and its MJCF.  Its mass is the wire's: steel density times the wire's length."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

import numpy as np

from hiro_msgs_py.validation import require_positive
from hiro_sim.errors import TaskError
from hiro_sim.mjcf import Attrs, Vec3, sub
from hiro_sim.objects.base import FreeObject, ObjectSpec, free_body

CAGE_SEGMENTS: Final[int] = 24
"""Straight capsules per circle of a wire cage (15 degrees each)."""

STEEL_DENSITY_KG_M3: Final[float] = 7850.0
"""Mild steel (the wire of a bent-wire ball)."""


@dataclass(frozen=True)
class Cage(FreeObject):
    """A ball of ``radius`` made of ``wires`` meridian circles (through the poles, equally
    spaced in azimuth) and, with ``equator``, a ring round its equator, of wire of
    ``wire_radius``, m.

    The body origin is the ball's centre (the fingers close round it).  Vertices lie half a
    segment off the poles and the equator, so the ball rests on a star of level chords of its
    meridians."""

    radius: float
    wire_radius: float
    wires: int
    equator: bool = True

    def __post_init__(self) -> None:
        require_positive("wire ball radius", self.radius, TaskError)
        require_positive("wire ball wire_radius", self.wire_radius, TaskError)
        if self.wires < 1 or self.wire_radius >= self.radius / 4:
            raise TaskError(f"a wire ball needs >= 1 meridian and a wire thinner than a quarter radius, got {self}")

    @property
    def height(self) -> float:
        return 2 * self.rest_z

    @property
    def reach(self) -> float:
        return self.radius + self.wire_radius

    @property
    def rest_z(self) -> float:
        # The bottom chords of the meridians rest on the table.
        return self.radius * math.cos(math.pi / CAGE_SEGMENTS) + self.wire_radius

    @property
    def wire_length(self) -> float:
        """Total length of wire, m (each circle a polygon of ``CAGE_SEGMENTS`` chords)."""
        chord = 2 * self.radius * math.sin(math.pi / CAGE_SEGMENTS)
        return (self.wires + self.equator) * CAGE_SEGMENTS * chord

    def steel_mass(self) -> float:
        """The ball's mass if its wire is steel, kg."""
        return STEEL_DENSITY_KG_M3 * math.pi * self.wire_radius**2 * self.wire_length

    def _circles(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(u, v)`` per circle: points ``radius (cos a u + sin a v)``, a = 2 pi (j + 0.5) / N."""
        up = np.array([0.0, 0.0, 1.0])
        out = []
        for k in range(self.wires):
            phi = math.pi / 2 + k * math.pi / self.wires  # k = 0: the meridian facing the palm
            out.append((np.array([math.cos(phi), math.sin(phi), 0.0]), up))
        if self.equator:
            out.append((np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])))
        return out

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        body = free_body(world, obj, pos)
        circles = self._circles()
        mass = obj.mass / (len(circles) * CAGE_SEGMENTS)
        for k, (u, v) in enumerate(circles):
            for i in range(CAGE_SEGMENTS):
                a0, a1 = (2 * math.pi * (j + 0.5) / CAGE_SEGMENTS for j in (i, i + 1))
                p0 = self.radius * (math.cos(a0) * u + math.sin(a0) * v)
                p1 = self.radius * (math.cos(a1) * u + math.sin(a1) * v)
                sub(
                    body,
                    "geom",
                    name=f"{obj.name}_wire{k}_{i}",
                    type="capsule",
                    size=(self.wire_radius,),
                    fromto=(*p0, *p1),
                    mass=mass,
                    material="wire",
                    **geom_common,
                )
