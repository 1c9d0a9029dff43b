"""cup: approach the mug from 100 mm above, hook its handle and lift it."""

from __future__ import annotations

from typing import Final

from hiro_sim.objects import Mug, ObjectSpec
from hiro_sim.tasks.hook import hook_task
from hiro_sim.tasks.spec import TaskSpec

CUP: Final[ObjectSpec] = ObjectSpec(
    "cup",
    Mug(radius=0.030, half_height=0.040, bar_radius=0.002, gap=0.020),
    0.080,
    (0.95, 0.95, 0.92, 1.0),
    friction=1.0,
    offset_xy=(0.002, -0.003),
    yaw=0.30,
    jitter_xy=0.0015,
    jitter_yaw=0.03,
)
"""A mug with a thin (4 mm, wire-like) handle bar: the curled fingers' hook between the
proximal and distal phalanges (thick links: ~3.5 mm of room) holds a 4 mm bar, not an 8 mm
one.  Placed 2 mm toward the fingertips and 3 mm toward the palm of the grasp point, so the bar
sits inside that hook when the PIPs curl instead of in the distal phalanges' sweep (which
pushes a thicker bar off the fingertips)."""

# The four fingers hook the handle, the thumb stays out of the way (the grasp
# scripted_grasp.py also uses).
TASK: Final[TaskSpec] = hook_task(
    "cup", "approach the cup from 100 mm above, grasp and lift it", CUP, grasp_gap_m=0.020
)
