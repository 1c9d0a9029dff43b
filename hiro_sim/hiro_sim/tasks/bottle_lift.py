"""bottle_lift: lift a 3 kg bottle with three fingers (thumb, index, middle; paper, Fig. 6b)."""

from __future__ import annotations

from typing import Final

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import Cylinder, ObjectSpec
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape

BOTTLE: Final[ObjectSpec] = ObjectSpec(
    "bottle", Cylinder(radius=0.045, half_height=0.110), 3.0, (0.55, 0.75, 0.95, 0.8), friction=1.2
)
"""A 90 mm wide, 220 mm tall bottle of 3 kg."""

# 3 kg: close slowly (2 s) and firmly, lift slowly.
TASK: Final[TaskSpec] = TaskSpec(
    "bottle_lift",
    "lift a 3 kg bottle with three fingers",
    BOTTLE,
    APPROACH_HEIGHT_M,
    LiftDetector,
    RailTiming(grasp_gap_m=0.015, dwell_s=3.0, lift_m=0.040, lift_speed=0.015),
    Synergy(hand_shape(**OPEN_PRESHAPE), hand_shape(thumb=(0, 60, 55), index=(0, 70, 80), middle=(0, 70, 80))),
    close_s=2.0,
)
