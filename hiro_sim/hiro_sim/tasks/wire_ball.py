"""wire_ball: approach the wire ball from 100 mm above, hook its nearest wire against the thumb
and lift it."""

from __future__ import annotations

from typing import Final

from hiro_sim.objects import Cage, ObjectSpec
from hiro_sim.tasks.hook import hook_task
from hiro_sim.tasks.spec import TaskSpec

BALL: Final[Cage] = Cage(radius=0.040, wire_radius=0.0015, wires=3, equator=False)
"""An 80 mm ball of three meridian circles of 3 mm steel wire (a bent-wire ball of the kind
sold as a decorative or puzzle ball: 60-100 mm, 2-4 mm wire)."""

WIRE_BALL: Final[ObjectSpec] = ObjectSpec(
    "wire_ball",
    BALL,
    BALL.steel_mass(),
    (0.6, 0.6, 0.65, 1.0),
    friction=1.0,
    offset_xy=(0.005, -0.003),
    jitter_xy=0.003,
    jitter_yaw=0.03,
)
"""The wire ball, 42 g (steel: 7850 kg/m^3 x its 0.75 m of 3 mm wire), the meridians 60 degrees
apart, one facing the palm.  Its nearest wire is placed inside the hook the curled fingers
make, 5 mm toward the fingertips and 3 mm toward the palm of the grasp point (the wearer's
success over seeds 1-40: 38; placed 2 mm toward the fingertips, as the mug's bar: 26); the
thumb closes on the ball from the wrist side, and the wire's curvature toward the poles keeps
it in the hook as the rail lifts."""

WIRE_BALL_THUMB: Final[tuple[float, float, float]] = (-20.0, 40.0, 20.0)
"""The thumb's ``(roll, pitch, pip)`` on the ball, deg: rolled palmar (the ball is larger
than the mug's handle), its pad on the ball's near upper wires (measured, seeds 1-10: 7 lifts
against 5 with ``HOOK_THUMB`` and 0 with the thumb left open)."""

# The hand comes down to the table (the middle and ring fingers at the ball's equator),
# hooks the nearest wire and closes the thumb on the ball.
TASK: Final[TaskSpec] = hook_task(
    "wire_ball",
    "approach the wire ball from 100 mm above, grasp and lift it",
    WIRE_BALL,
    grasp_gap_m=0.0,
    thumb=WIRE_BALL_THUMB,
)
