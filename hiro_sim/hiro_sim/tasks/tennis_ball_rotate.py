"""tennis_ball_rotate: starting close to a tennis ball, roll it round in the hand with
repeated finger strokes (paper Fig. 9f)."""

from __future__ import annotations

import dataclasses
import math
from typing import Final

import numpy as np

from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim.objects import ObjectSpec
from hiro_sim.success import RotationDetector
from hiro_sim.tasks.foam_rotate import CLOSE_START_HEIGHT_M
from hiro_sim.tasks.spec import RailTiming, Sweep, Synergy, TaskSpec
from hiro_sim.tasks.tennis_ball import TENNIS_BALL

TENNIS_BALL_NEAR: Final[ObjectSpec] = dataclasses.replace(
    TENNIS_BALL, offset_xy=(0.030, 0.0), jitter_xy=0.004, jitter_yaw=math.radians(15.0)
)
"""The tennis ball of ``tennis_ball`` (ITF: 65.4-68.6 mm, 56.0-59.4 g), 30 mm toward the
fingertips of the grasp point, under the middle phalanges."""

TASK: Final[TaskSpec] = TaskSpec(
    "tennis_ball_rotate",
    "starting close to a tennis ball, rotate it in hand",
    TENNIS_BALL_NEAR,
    CLOSE_START_HEIGHT_M,
    RotationDetector,
    RailTiming(settle_s=0.3, descend_speed=0.02, grasp_gap_m=0.0, dwell_s=6.0, lift_m=0.0, hold_s=1.0),
    Synergy(np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS)),
    sweep=Sweep(("index", "middle", "ring"), ((0.0, 70.0, 60.0),), phase="rotating", cycles=6),
)
