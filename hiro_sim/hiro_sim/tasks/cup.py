"""cup: approach an ordinary mug from 100 mm above, grasp its handle (fingers through it, the
thumb on it) and lift it."""

from __future__ import annotations

from typing import Final

from hiro_sim.objects import Mug, ObjectSpec
from hiro_sim.tasks.hook import hook_task
from hiro_sim.tasks.spec import TaskSpec

MUG: Final[Mug] = Mug(
    radius=0.041,
    half_height=0.0475,
    wall=0.005,
    handle_radius=0.004,
    handle_gap=0.022,
    handle_opening=0.056,
    handle_z=0.003,
)
"""A standard 11 oz ceramic mug (``hiro_sim.objects.mug``): 82 mm across, 95 mm tall, 5 mm
wall; an 8 mm thick handle (the slim handle of a porcelain mug; stoneware handles are 10-12
mm: this hand's fingers, 17 + 16 + 16 mm phalanges 13-15 mm thick, leave a hook too small
for them) with a 22 x 56 mm clear opening whose middle is 50.5 mm above the table (its arms
6.5 mm below the rim and 12.5 mm above the foot)."""

CUP: Final[ObjectSpec] = ObjectSpec(
    "cup",
    MUG,
    0.320,
    (0.95, 0.95, 0.92, 1.0),
    friction=1.0,
    offset_xy=(0.002, -0.003),
    yaw=0.0,
    jitter_xy=0.0015,
    jitter_yaw=0.03,
)
"""The mug, 320 g (an 11 oz ceramic mug weighs 300-350 g), its handle toward the palm, its
bar 2 mm toward the fingertips and 3 mm toward the palm of the grasp point (inside the hook
the curled fingers make)."""

# The fingers come down to the table beside the handle (ring, middle and index inside its
# opening, the little finger below it), hook the bar and the thumb closes on it from the wrist
# side (the grasp scripted_grasp.py also uses).
TASK: Final[TaskSpec] = hook_task(
    "cup", "approach the cup from 100 mm above, grasp and lift it", CUP, grasp_gap_m=0.0015
)
