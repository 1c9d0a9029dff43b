"""toy_ball: grasp a soft toy ball in a five-finger wrap and lift it (paper Fig. 9)."""

from __future__ import annotations

import dataclasses
from typing import Final

from hiro_sim.objects import ObjectSpec, Sphere
from hiro_sim.tasks.spec import TaskSpec
from hiro_sim.tasks.tennis_ball import TASK as TENNIS_BALL_TASK

TOY_BALL: Final[ObjectSpec] = ObjectSpec(
    "toy_ball", Sphere(radius=0.0315), 0.025, (0.90, 0.25, 0.30, 1.0), friction=1.1, solref=(0.015, 0.9)
)
"""A 63 mm foam (PU) toy ball of 25 g, soft contact (a typical stress ball; the paper gives
no size)."""

TASK: Final[TaskSpec] = dataclasses.replace(
    TENNIS_BALL_TASK, name="toy_ball", description="grasp a toy ball and lift it", obj=TOY_BALL
)
"""Grasped and lifted as the tennis ball is (``tennis_ball``: a five-finger wrap)."""
