"""foam_rotate: starting close to the foam block, rotate it in hand (no lift)."""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim.objects import Box, ObjectSpec
from hiro_sim.success import RotationDetector
from hiro_sim.tasks.spec import RailTiming, Sweep, Synergy, TaskSpec

CLOSE_START_HEIGHT_M: Final[float] = 0.010
"""The hand starts 'in close proximity' to the foam (paper): fingertips 10 mm above its top."""

FOAM_ROTATE: Final[ObjectSpec] = ObjectSpec(
    "foam",
    Box(half_x=0.040, half_y=0.025, half_z=0.025),
    0.030,
    (0.93, 0.85, 0.55, 1.0),
    friction=1.2,
    solref=(0.02, 1.0),
    material="foam",
    offset_xy=(0.055, -0.005),
    jitter_xy=0.005,
    jitter_yaw=math.radians(15.0),
)
"""An 80 x 50 x 50 mm foam block (soft contacts; the rotation pushes its end, it has no
handle to hook), 30 g: a polyurethane block this size weighs ~5 g (packaging foam, 16-32
kg/m^3) and a denser upholstery foam (~60 kg/m^3) 12 g; the heavier block is the harder
push.  The hand starts close to it (paper), so it stands 55 mm toward the fingertips and 5 mm
nearer the palm than the grasp point (its near end along the fingers, its far end beyond the
fingertips, free to swing round), placement jitter +-5 mm, yaw +-15 deg."""

# Starts 10 mm above the foam; descends onto it, rotates it during a long dwell, no lift.
# The hand comes down to the table (gap 0): the little and ring fingers at the block's lower
# and upper half, the middle finger at its top edge.  The hand stays open; middle, ring and
# little (the block's near end lies along the fingers, its far end beyond the fingertips) push
# the near end away: the block turns about the vertical, its far end swinging past the
# fingertips into free space (so it stays turned when the fingers let go); six flex-and-return
# strokes.
TASK: Final[TaskSpec] = TaskSpec(
    "foam_rotate",
    "starting close to the foam block, rotate it in hand",
    FOAM_ROTATE,
    CLOSE_START_HEIGHT_M,
    RotationDetector,
    RailTiming(settle_s=0.3, descend_speed=0.02, grasp_gap_m=0.0, dwell_s=6.0, lift_m=0.0, hold_s=1.0),
    Synergy(np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS)),
    sweep=Sweep(("middle", "ring", "little"), ((0.0, 90.0, 45.0),), phase="rotating", cycles=6),
)
