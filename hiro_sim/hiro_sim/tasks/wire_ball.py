"""wire_ball: approach the wire ball from 100 mm above, hook its nearest wire and lift it."""

from __future__ import annotations

from typing import Final

from hiro_sim.objects import Cage, ObjectSpec
from hiro_sim.tasks.hook import hook_task
from hiro_sim.tasks.spec import TaskSpec

WIRE_BALL: Final[ObjectSpec] = ObjectSpec(
    "wire_ball",
    Cage(radius=0.040, wire_radius=0.0015, wires=3),
    0.030,
    (0.6, 0.6, 0.65, 1.0),
    friction=1.0,
    offset_xy=(0.002, -0.003),
    jitter_xy=0.003,
    jitter_yaw=0.03,
)
"""An 80 mm wire ball: three meridian circles of 3 mm wire through the poles (60 degrees
apart), one facing the palm.  Its nearest wire is placed like the mug's handle bar, inside
the hook the curled fingers make; the wire's curvature toward the poles keeps it in the hook
as the rail lifts."""

# The hand comes down to the table (the middle and ring fingers at the ball's equator)
# and hooks the nearest wire.
TASK: Final[TaskSpec] = hook_task(
    "wire_ball", "approach the wire ball from 100 mm above, grasp and lift it", WIRE_BALL, grasp_gap_m=0.0
)
