"""box: grasp a small box standing on the table and lift it (paper Fig. 9)."""

from __future__ import annotations

from typing import Final

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import Box, ObjectSpec
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape

BOX: Final[ObjectSpec] = ObjectSpec(
    "box", Box(half_x=0.025, half_y=0.020, half_z=0.035), 0.060, (0.70, 0.55, 0.35, 1.0), friction=1.0
)
"""A 50 x 40 x 70 mm cardboard box of 60 g (a small gift box; the paper gives no size), its
40 mm side toward the palm."""

TASK: Final[TaskSpec] = TaskSpec(
    "box",
    "grasp a small box and lift it",
    BOX,
    APPROACH_HEIGHT_M,
    LiftDetector,
    RailTiming(grasp_gap_m=0.020, dwell_s=2.0),
    Synergy(
        hand_shape(**OPEN_PRESHAPE),
        hand_shape(thumb=(10, 65, 50), index=(0, 65, 80), middle=(0, 65, 80), ring=(0, 65, 80), little=(0, 65, 80)),
    ),
)
