"""tennis_ball: grasp a tennis ball in a five-finger wrap and lift it."""

from __future__ import annotations

from typing import Final

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import ObjectSpec, Sphere
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape

TENNIS_BALL: Final[ObjectSpec] = ObjectSpec(
    "tennis_ball", Sphere(radius=0.0335), 0.058, (0.80, 0.95, 0.20, 1.0), friction=1.0, solref=(0.01, 0.8)
)
"""A 67 mm, 58 g ball with a soft contact."""

TASK: Final[TaskSpec] = TaskSpec(
    "tennis_ball",
    "grasp a tennis ball",
    TENNIS_BALL,
    APPROACH_HEIGHT_M,
    LiftDetector,
    RailTiming(dwell_s=2.0),
    Synergy(
        hand_shape(**OPEN_PRESHAPE),
        hand_shape(thumb=(10, 65, 50), index=(0, 60, 75), middle=(0, 60, 75), ring=(0, 60, 75), little=(0, 60, 75)),
    ),
)
