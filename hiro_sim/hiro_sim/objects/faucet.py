"""A faucet (pure): a cross handle on a spindle, hinged on a base fixed to the table; its MJCF."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

from hiro_sim.mjcf import Attrs, Vec3, sub
from hiro_sim.objects.base import ObjectSpec

FAUCET_HANDLE_HEIGHT: Final[float] = 0.03
"""Height of the faucet's cross handle above its base, metres."""

FAUCET_DAMPING: Final[float] = 0.02
FAUCET_FRICTIONLOSS: Final[float] = 0.01
"""Hinge damping (N*m*s/rad) and dry friction (N*m) of the faucet handle."""


@dataclass(frozen=True)
class Faucet:
    """Two crossed levers (``lever_half`` long, ``lever_half_width`` square, half sizes) on a
    spindle of ``hub_radius`` above a cylindrical body (``base_radius``,
    ``base_half_height``), m.  The base body (``<name>_base``) sits on the table; the handle
    body (``<name>``) turns about +z on the hinge ``<name>_handle``."""

    lever_half: float
    lever_half_width: float
    base_radius: float
    base_half_height: float
    hub_radius: float
    hinged = True
    grasped_feature = (0.0, 0.0)
    rest_z = 0.0  # the base's origin is on the table

    @property
    def height(self) -> float:
        return 2 * self.base_half_height + FAUCET_HANDLE_HEIGHT

    @property
    def reach(self) -> float:
        return self.lever_half

    @property
    def tracked_offset(self) -> tuple[float, float, float]:
        """The handle body sits on top of the base."""
        return (0.0, 0.0, 2.0 * self.base_half_height)

    def add_mjcf(self, world: ET.Element, asset: ET.Element, obj: ObjectSpec, pos: Vec3, geom_common: Attrs) -> None:
        lever_half, lever_w = self.lever_half, self.lever_half_width
        base_r, base_half_h, hub_r = self.base_radius, self.base_half_height, self.hub_radius
        base = sub(world, "body", name=f"{obj.name}_base", pos=pos)
        sub(
            base,
            "geom",
            name=f"{obj.name}_base_geom",
            type="cylinder",
            size=(base_r, base_half_h),
            pos=(0, 0, base_half_h),
            rgba=obj.rgba,
            **geom_common,
        )
        handle = sub(base, "body", name=obj.name, pos=(0, 0, 2 * base_half_h))
        sub(
            handle,
            "joint",
            name=f"{obj.name}_handle",
            type="hinge",
            axis=(0, 0, 1),
            damping=FAUCET_DAMPING,
            frictionloss=FAUCET_FRICTIONLOSS,
        )
        # The spindle ends below the levers: a finger at the levers' height meets only them.
        hub_h = FAUCET_HANDLE_HEIGHT / 2.0 - lever_w
        sub(
            handle,
            "geom",
            name=f"{obj.name}_hub",
            type="cylinder",
            size=(hub_r, hub_h),
            pos=(0, 0, hub_h),
            rgba=obj.rgba,
            mass=obj.mass / 3,
            **geom_common,
        )
        for k, yaw in enumerate((0.0, math.pi / 2)):
            sub(
                handle,
                "geom",
                name=f"{obj.name}_lever{k}",
                type="box",
                size=(lever_half, lever_w, lever_w),
                pos=(0, 0, FAUCET_HANDLE_HEIGHT - lever_w),
                euler=(0, 0, yaw),
                rgba=(0.85, 0.2, 0.2, 1),
                mass=obj.mass / 3,
                **geom_common,
            )

    def home_qpos(self, pos: tuple[float, float, float], yaw: float) -> list[float]:
        return [yaw]
