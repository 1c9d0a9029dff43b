"""Objects that are one MuJoCo primitive geom on a free body: box, cylinder, sphere (pure)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import astuple, dataclass

from hiro_sim.mjcf import Attrs, AttrValue, Vec3, sub
from hiro_sim.objects.base import FreeObject, ObjectSpec, free_body


class _Primitive(FreeObject):
    """A free body with one ``type`` geom whose MuJoCo size is the dataclass's fields.

    ``up_axis``: the size entry that is the half height (the body origin rests that high
    above the table); ``palm_axis``: the size entry toward the palm (the reach)."""

    type: str
    up_axis: int
    palm_axis: int

    @property
    def size(self) -> tuple[float, ...]:
        return tuple(float(v) for v in astuple(self))  # type: ignore[call-overload]

    @property
    def height(self) -> float:
        return 2 * self.size[self.up_axis]

    @property
    def reach(self) -> float:
        return self.size[self.palm_axis]

    @property
    def rest_z(self) -> float:
        return self.size[self.up_axis]

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        body = free_body(world, obj, pos)
        attrs: dict[str, AttrValue] = {
            "name": f"{obj.name}_geom",
            "type": self.type,
            "size": self.size,
            "mass": obj.mass,
            **geom_common,
        }
        if obj.material is not None:
            attrs["material"] = obj.material
        else:
            attrs["rgba"] = obj.rgba
        sub(body, "geom", **attrs)


@dataclass(frozen=True)
class Box(_Primitive):
    """A box of half extents ``half_x`` (along the fingers), ``half_y`` (toward the palm),
    ``half_z`` (up), m."""

    half_x: float
    half_y: float
    half_z: float
    type, up_axis, palm_axis = "box", 2, 1


@dataclass(frozen=True)
class Cylinder(_Primitive):
    """An upright cylinder: ``radius``, ``half_height``, m."""

    radius: float
    half_height: float
    type, up_axis, palm_axis = "cylinder", 1, 0


@dataclass(frozen=True)
class Sphere(_Primitive):
    """A ball of ``radius``, m."""

    radius: float
    type, up_axis, palm_axis = "sphere", 0, 0
