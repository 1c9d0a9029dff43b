"""Objects that are one MuJoCo primitive geom on a free body: box, cylinder, sphere (pure)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

from hiro_sim.mjcf import AttrValue, sub
from hiro_sim.objects.base import ObjectSpec, free_body, free_home_qpos


class _Primitive:
    """The shared part: a free body with one ``<type>`` geom of ``size``."""

    type: str
    hinged = False
    grasped_feature = (0.0, 0.0)
    tracked_offset = (0.0, 0.0, 0.0)

    @property
    def size(self) -> tuple[float, ...]:
        raise NotImplementedError

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec,
                 pos: tuple[float, float, float], geom_common: dict[str, AttrValue]) -> None:
        body = free_body(world, obj, pos)
        attrs: dict[str, AttrValue] = {"name": f"{obj.name}_geom", "type": self.type,
                                       "size": self.size, "mass": obj.mass, **geom_common}
        if obj.material is not None:
            attrs["material"] = obj.material
        else:
            attrs["rgba"] = obj.rgba
        sub(body, "geom", **attrs)

    def home_qpos(self, pos: tuple[float, float, float], yaw: float) -> list[float]:
        return free_home_qpos(pos, yaw)


@dataclass(frozen=True)
class Box(_Primitive):
    """A box of half extents ``half_x`` (along the fingers), ``half_y`` (toward the palm),
    ``half_z`` (up), m."""

    half_x: float
    half_y: float
    half_z: float
    type = "box"

    @property
    def size(self) -> tuple[float, ...]:
        return (self.half_x, self.half_y, self.half_z)

    @property
    def height(self) -> float:
        return 2 * self.half_z

    @property
    def reach(self) -> float:
        return self.half_y

    @property
    def rest_z(self) -> float:
        return self.half_z


@dataclass(frozen=True)
class Cylinder(_Primitive):
    """An upright cylinder: ``radius``, ``half_height``, m."""

    radius: float
    half_height: float
    type = "cylinder"

    @property
    def size(self) -> tuple[float, ...]:
        return (self.radius, self.half_height)

    @property
    def height(self) -> float:
        return 2 * self.half_height

    @property
    def reach(self) -> float:
        return self.radius

    @property
    def rest_z(self) -> float:
        return self.half_height


@dataclass(frozen=True)
class Sphere(_Primitive):
    """A ball of ``radius``, m."""

    radius: float
    type = "sphere"

    @property
    def size(self) -> tuple[float, ...]:
        return (self.radius,)

    @property
    def height(self) -> float:
        return 2 * self.radius

    @property
    def reach(self) -> float:
        return self.radius

    @property
    def rest_z(self) -> float:
        return self.radius
