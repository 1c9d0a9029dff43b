"""An egg-crate (convoluted) foam piece (pure): its profile, the one source of its sizes, and
its MJCF (a base slab and convex-mesh bumps)."""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

import numpy as np

from hiro_msgs_py.validation import require_positive
from hiro_sim.errors import TaskError
from hiro_sim.mjcf import Attrs, AttrValue, Vec3, sub
from hiro_sim.objects.base import FreeObject, ObjectSpec, free_body


@dataclass(frozen=True)
class EggCrate(FreeObject):
    """The profile of an egg-crate (convoluted) foam piece, metres; the single source of its
    sizes and the geometry of the foam_grasp object.

    A ``length`` x ``height`` base slab ``base`` thick whose one face carries a square grid of
    domed bumps, ``bump_height`` high and ``pitch`` apart, each ``pitch`` across at its foot
    (neighbours meet in the valleys; the profile across a bump is ``h (1 + cos(pi r / R)) / 2``,
    ``R`` = pitch / 2).  The piece is cut along lines of peaks on all four edges (length and
    height are whole numbers of pitches), so its edges carry half bumps (quarter bumps at
    the corners): each edge is a ridge.  Along the hooked end (+x) a ``lip`` of that width is
    the bare base (0: no lip, the end is a ridge too); ``length - lip`` is then the whole
    number of pitches.  It stands on its bottom edge.
    """

    length: float
    height: float
    base: float
    bump_height: float
    pitch: float
    lip: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self)[:5]:
            require_positive(f"egg-crate {f.name}", getattr(self, f.name), TaskError)
        if not (math.isfinite(self.lip) and 0.0 <= self.lip < self.length):
            raise TaskError(f"egg-crate lip must be in [0, length), got {self}")
        for name, size in (("length - lip", self.length - self.lip), ("height", self.height)):
            n = size / self.pitch
            if abs(n - round(n)) > 1e-6 or round(n) < 1:
                raise TaskError(
                    f"egg-crate {name} must be a whole number (>= 1) of pitches (cut along lines of peaks), got {self}"
                )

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

    @property
    def reach(self) -> float:
        """Half the base: the lip (bare base) is what the fingers close on."""
        return self.base / 2.0

    @property
    def rest_z(self) -> float:
        return self.height / 2.0

    @property
    def grasped_feature(self) -> tuple[float, float]:
        """The body origin is the centre of the base slab (what the detectors follow); with a
        lip the fingers close on the hooked end (the lip's edge, ``length / 2`` along +x),
        without one on the piece's middle."""
        return (self.length / 2.0, 0.0) if self.lip > 0 else (0.0, 0.0)

    @property
    def volume(self) -> float:
        """Volume of the piece (base and bumps), m^3."""
        bumps = sum(
            _bump_volume(self) * (0.5 if cx else 1.0) * (0.5 if cz else 1.0) for _, _, cx, cz in self.bump_centres()
        )
        return self.length * self.height * self.base + bumps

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

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        add_egg_crate(self, world, asset, obj, pos, geom_common)


EGG_CRATE_RINGS: Final[int] = 4
EGG_CRATE_SIDES: Final[int] = 16
"""Resolution of an egg-crate bump's mesh: rings from the foot to the peak, points per full
circle."""


def egg_crate_bump_vertices(crate: EggCrate, cut_x: int = 0, cut_z: int = 0) -> np.ndarray:
    """``(K, 3)`` vertices of one bump in its own frame (m): a dome of the egg-crate profile
    (``EggCrate``) rising along +y from a foot 0.5 mm inside the base (so it joins the base
    without a seam), the foot circle in the x-z plane.  ``cut_x`` / ``cut_z`` (+1 / -1) keep
    only the half with x (z) >= 0 / <= 0 (a bump on a cut edge).  MuJoCo collides with the
    convex hull."""
    foot = crate.pitch / 2.0
    sink = min(0.0005, crate.base / 2.0)
    # The sector of the foot circle that is kept (angle a: x = r cos a, z = r sin a).
    lo, hi = 0.0, 2.0 * math.pi
    if cut_x and cut_z:
        start = {(1, 1): 0.0, (-1, 1): 0.5, (-1, -1): 1.0, (1, -1): 1.5}[(cut_x, cut_z)]
        lo, hi = start * math.pi, (start + 0.5) * math.pi
    elif cut_z:
        lo, hi = (0.0, math.pi) if cut_z > 0 else (math.pi, 2.0 * math.pi)
    elif cut_x:
        lo, hi = (-0.5 * math.pi, 0.5 * math.pi) if cut_x > 0 else (0.5 * math.pi, 1.5 * math.pi)
    full = (lo, hi) == (0.0, 2.0 * math.pi)
    n = max(2, round(EGG_CRATE_SIDES * (hi - lo) / (2.0 * math.pi)))
    points = []
    for k in range(EGG_CRATE_RINGS):
        r = foot * (1.0 - k / EGG_CRATE_RINGS)
        y = crate.bump_height * (1.0 + math.cos(math.pi * r / foot)) / 2.0 if k else -sink
        for j in range(n if full else n + 1):
            a = lo + (hi - lo) * j / n
            points.append((r * math.cos(a), y, r * math.sin(a)))
    points.append((0.0, crate.bump_height, 0.0))
    if not full:  # the cut faces: the axis down to the foot
        points.append((0.0, -sink, 0.0))
    return np.array(points)


def _bump_volume(crate: EggCrate) -> float:
    """Volume of one whole bump above the base, m^3 (the profile integrated over its foot)."""
    return math.pi * (crate.pitch / 2.0) ** 2 * crate.bump_height * (0.5 - 2.0 / math.pi**2)


def add_egg_crate(
    crate: EggCrate,
    world: ET.Element,
    asset: ET.Element,
    obj: ObjectSpec,
    pos: tuple[float, float, float],
    geom_common: dict[str, AttrValue],
) -> None:
    """An egg-crate foam piece (``EggCrate``): the base slab and its bumps, geoms
    of one body, the mass shared by volume.  Body origin: the centre of the base slab; the
    hooked end is at +x, the bumps on the +y face (away from the palm)."""
    body = free_body(world, obj, pos)
    centres = crate.bump_centres()
    meshes: dict[tuple[int, int], str] = {}
    for _, _, cut_x, cut_z in centres:
        if (cut_x, cut_z) not in meshes:
            name = f"{obj.name}_bump" + "".join(
                f"_{axis}{'+' if c > 0 else '-'}" for axis, c in (("x", cut_x), ("z", cut_z)) if c
            )
            meshes[(cut_x, cut_z)] = name
            sub(asset, "mesh", name=name, vertex=egg_crate_bump_vertices(crate, cut_x, cut_z).ravel().tolist())
    base_volume = crate.length * crate.height * crate.base
    bump_volumes = [_bump_volume(crate) * (0.5 if cx else 1.0) * (0.5 if cz else 1.0) for _, _, cx, cz in centres]
    density = obj.mass / crate.volume
    sub(
        body,
        "geom",
        name=f"{obj.name}_geom",
        type="box",
        size=(crate.length / 2.0, crate.base / 2.0, crate.height / 2.0),
        mass=density * base_volume,
        material="foam",
        **geom_common,
    )
    for k, ((x, z, cut_x, cut_z), volume) in enumerate(zip(centres, bump_volumes, strict=True)):
        sub(
            body,
            "geom",
            name=f"{obj.name}_bump{k}",
            type="mesh",
            mesh=meshes[(cut_x, cut_z)],
            pos=(x, crate.base / 2.0, z),
            mass=density * volume,
            material="foam",
            **geom_common,
        )
