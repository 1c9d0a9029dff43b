"""glue_bottle: grasp a glue bottle standing on the table in a five-finger wrap and lift it
(paper Fig. 9)."""

from __future__ import annotations

from typing import Final

from hiro_sim.objects import Cylinder, ObjectSpec
from hiro_sim.tasks._lift import lift_task
from hiro_sim.tasks.spec import RailTiming, TaskSpec

GLUE_BOTTLE: Final[ObjectSpec] = ObjectSpec(
    "glue_bottle", Cylinder(radius=0.016, half_height=0.055), 0.070, (0.95, 0.85, 0.30, 1.0), friction=1.0
)
"""A 50 ml bottle of PVA glue: 32 mm across, 110 mm tall, 70 g full (a typical retail bottle;
the paper gives no size)."""

TASK: Final[TaskSpec] = lift_task(
    "glue_bottle",
    "grasp a glue bottle and lift it",
    GLUE_BOTTLE,
    RailTiming(grasp_gap_m=0.030, dwell_s=2.0),
    thumb=(10, 65, 50),
    index=(0, 70, 85),
    middle=(0, 70, 85),
    ring=(0, 70, 85),
    little=(0, 70, 85),
)
