"""key: pinch a house key standing in a key block between thumb and index and lift it out
(paper Fig. 9)."""

from __future__ import annotations

from typing import Final

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import ObjectSpec
from hiro_sim.objects.in_stand import InStand, key_parts
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape

KEY: Final[ObjectSpec] = ObjectSpec(
    "key", InStand(key_parts()), 0.006, (0.80, 0.70, 0.35, 1.0), friction=1.0, jitter_xy=0.0, jitter_yaw=0.0
)
"""A house key: 35 mm blade, 24 mm bow, 2 mm thick, 6 g (a common pin-tumbler key is
55-60 mm long and 5-7 g), standing blade down 15 mm deep in a key block.  The block fixes its pose: the seeds vary
the wearer and the rail only."""

TASK: Final[TaskSpec] = TaskSpec(
    "key",
    "pinch a key and lift it out of its block",
    KEY,
    APPROACH_HEIGHT_M,
    LiftDetector,
    RailTiming(grasp_gap_m=0.030, dwell_s=2.0, lift_m=0.060),
    Synergy(hand_shape(**OPEN_PRESHAPE), hand_shape(thumb=(0, 60, 45), index=(10, 55, 65))),
)
