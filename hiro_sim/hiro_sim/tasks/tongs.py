"""tongs: pick sugar tongs out of a utensil holder with a thumb-index-middle pinch (paper
Fig. 9)."""

from __future__ import annotations

from typing import Final

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import ObjectSpec
from hiro_sim.objects.in_stand import InStand, tongs_parts
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape

TONGS: Final[ObjectSpec] = ObjectSpec(
    "tongs", InStand(tongs_parts()), 0.025, (0.75, 0.75, 0.78, 1.0), friction=0.9, jitter_xy=0.0, jitter_yaw=0.0
)
"""Stainless sugar tongs, 122 mm long, arms 12 mm wide, 25 g (a common pair is 100-130 mm and
20-30 g), standing hinge end down in a holder.  The holder fixes its pose: the seeds vary the
wearer and the rail only."""

TASK: Final[TaskSpec] = TaskSpec(
    "tongs",
    "pick tongs out of their holder",
    TONGS,
    APPROACH_HEIGHT_M,
    LiftDetector,
    RailTiming(grasp_gap_m=0.040, dwell_s=2.0, lift_m=0.060),
    Synergy(hand_shape(**OPEN_PRESHAPE), hand_shape(thumb=(0, 60, 45), index=(5, 60, 70), middle=(0, 60, 70))),
)
