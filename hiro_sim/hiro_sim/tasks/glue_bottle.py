"""glue_bottle: grasp a glue bottle standing on the table in a five-finger wrap and lift it
(paper Fig. 9)."""

from __future__ import annotations

from typing import Final

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import Cylinder, ObjectSpec
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape

GLUE_BOTTLE: Final[ObjectSpec] = ObjectSpec(
    "glue_bottle", Cylinder(radius=0.016, half_height=0.055), 0.070, (0.95, 0.85, 0.30, 1.0), friction=1.0
)
"""A 50 ml bottle of PVA glue: 32 mm across, 110 mm tall, 70 g full (a typical retail bottle;
the paper gives no size)."""

TASK: Final[TaskSpec] = TaskSpec(
    "glue_bottle",
    "grasp a glue bottle and lift it",
    GLUE_BOTTLE,
    APPROACH_HEIGHT_M,
    LiftDetector,
    RailTiming(grasp_gap_m=0.030, dwell_s=2.0),
    Synergy(
        hand_shape(**OPEN_PRESHAPE),
        hand_shape(thumb=(10, 65, 50), index=(0, 70, 85), middle=(0, 70, 85), ring=(0, 70, 85), little=(0, 70, 85)),
    ),
)
