"""The paper's set-up as data (pure): the table and the linear guide that carries the hand.

World frame: z up, metres; the table top is at ``TABLE_TOP_Z``; the rail carries the hand
vertically above the table centre.
"""

from __future__ import annotations

from typing import Final

TABLE_TOP_Z: Final[float] = 0.40
"""Height of the table top above the floor, metres."""

TABLE_HALF_SIZE: Final[tuple[float, float, float]] = (0.30, 0.30, 0.02)

RAIL_TRAVEL_M: Final[float] = 0.450
"""Valid travel of the linear guide (paper, Fig. 10a)."""

RAIL_MAX_SPEED_MPS: Final[float] = 0.05
"""How fast the stepper-driven carriage follows a new target (trapezoid-free, constant speed)."""

__all__ = ["RAIL_MAX_SPEED_MPS", "RAIL_TRAVEL_M", "TABLE_HALF_SIZE", "TABLE_TOP_Z"]
