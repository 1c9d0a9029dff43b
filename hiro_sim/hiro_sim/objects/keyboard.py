"""A keyboard to type on (pure): the paper's 433 x 125 x 30 mm keyboard (Fig. 9g) with the
15 letter keys of its left half on springs, and its MJCF.

Sizes: the base is the paper's keyboard; the keys follow the ANSI layout (19.05 mm pitch, the
home row 0.25 key right of the top row, the bottom row 0.5 key right of the home row) with
15 mm key caps, 4 mm travel and actuation at 2 mm under about 0.55 N (a membrane keyboard's
55 gf).  World frame: z up; rows run along -y (A to G), the top row lies toward +x.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

import numpy as np

from hiro_sim.mjcf import sub

KEY_PITCH_M: Final[float] = 0.01905
ROWS: Final[tuple[tuple[str, float, float], ...]] = (("QWERT", 1.0, 0.0), ("ASDFG", 0.0, 0.25), ("ZXCVB", -1.0, 0.75))
"""(letters, row offset toward +x in pitches, stagger toward the right (-y) in pitches)."""


@dataclass(frozen=True)
class Keyboard:
    """The keyboard: ``base`` half sizes (m), key cap half size, cap height, ``travel`` and
    ``actuation`` depth (m), ``key_force_n`` at the actuation depth, key mass (kg)."""

    base: tuple[float, float, float] = (0.2165, 0.0625, 0.015)
    cap_half: float = 0.0075
    cap_half_height: float = 0.004
    travel: float = 0.004
    actuation: float = 0.002
    key_force_n: float = 0.55
    key_mass: float = 0.004

    @property
    def stiffness(self) -> float:
        """The key spring, N/m (``key_force_n`` at ``actuation``)."""
        return self.key_force_n / self.actuation

    def key_offsets(self) -> dict[str, np.ndarray]:
        """Key centre (x, y) relative to A, m, per letter."""
        out = {}
        for letters, row_x, stagger in ROWS:
            for i, letter in enumerate(letters):
                out[letter] = np.array([row_x * KEY_PITCH_M, -(i + stagger - 0.25) * KEY_PITCH_M])
        return out

    def add_mjcf(self, world: ET.Element, a_top: tuple[float, float, float]) -> list[str]:
        """A fixed base and one key per letter; ``a_top``: the centre of A's cap top (world, m).
        Returns the key joint names (``key_<letter>``), letter order of ``key_offsets``."""
        bx, by, bz = self.base
        offsets = self.key_offsets()
        centre = np.mean(list(offsets.values()), axis=0)
        top_z = a_top[2] - 2 * self.cap_half_height - self.travel - 0.001
        sub(
            world,
            "geom",
            name="keyboard_base",
            type="box",
            size=self.base,
            pos=(a_top[0] + centre[0], a_top[1] + centre[1] - by + 0.06, top_z - bz),
            rgba=(0.15, 0.15, 0.17, 1.0),
            contype="1",
            conaffinity="3",
        )
        joints = []
        for letter, (dx, dy) in offsets.items():
            body = sub(
                world,
                "body",
                name=f"key_{letter}_cap",
                pos=(a_top[0] + dx, a_top[1] + dy, a_top[2] - self.cap_half_height),
            )
            sub(
                body,
                "joint",
                name=f"key_{letter}",
                type="slide",
                axis=(0, 0, 1),
                range=(-self.travel, 0.0),
                limited="true",
                stiffness=self.stiffness,
                springref=0.0,
                damping=0.5,
            )
            sub(
                body,
                "geom",
                name=f"key_{letter}_geom",
                type="box",
                size=(self.cap_half, self.cap_half, self.cap_half_height),
                mass=self.key_mass,
                rgba=(0.85, 0.85, 0.82, 1.0) if letter in "GREAT" else (0.55, 0.55, 0.55, 1.0),
                friction=(0.8, 0.01, 0.001),
                contype="1",
                conaffinity="3",
            )
            joints.append(f"key_{letter}")
        return joints


__all__ = ["KEY_PITCH_M", "ROWS", "Keyboard"]
