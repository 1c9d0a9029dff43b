"""toy_ball: grasp a soft toy ball in a five-finger wrap and lift it (paper Fig. 9)."""

from __future__ import annotations

from typing import Final

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import ObjectSpec, Sphere
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape

TOY_BALL: Final[ObjectSpec] = ObjectSpec(
    "toy_ball", Sphere(radius=0.0315), 0.025, (0.90, 0.25, 0.30, 1.0), friction=1.1, solref=(0.015, 0.9)
)
"""A 63 mm foam (PU) toy ball of 25 g, soft contact (a typical stress ball; the paper gives
no size)."""

TASK: Final[TaskSpec] = TaskSpec(
    "toy_ball",
    "grasp a toy ball and lift it",
    TOY_BALL,
    APPROACH_HEIGHT_M,
    LiftDetector,
    RailTiming(dwell_s=2.0),
    Synergy(
        hand_shape(**OPEN_PRESHAPE),
        hand_shape(thumb=(10, 65, 50), index=(0, 60, 75), middle=(0, 60, 75), ring=(0, 60, 75), little=(0, 60, 75)),
    ),
)
