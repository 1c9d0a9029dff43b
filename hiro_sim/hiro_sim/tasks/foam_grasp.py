"""foam_grasp: approach the egg-crate foam piece from 100 mm above, hook its lip against the
thumb and lift it."""

from __future__ import annotations

from typing import Final

from hiro_sim.objects import EggCrate, ObjectSpec
from hiro_sim.tasks.hook import hook_task
from hiro_sim.tasks.spec import TaskSpec

FOAM_CRATE: Final[EggCrate] = EggCrate(
    length=0.035, height=0.080, base=0.0055, bump_height=0.012, pitch=0.020, lip=0.015
)
"""The piece: 35 mm long (along the fingers) x 80 mm tall, 17.5 mm thick: a 5.5 mm base with
12 mm bumps on a 20 mm grid (cut along lines of peaks: a ridge of half bumps at its far end,
another where its 15 mm bare lip begins, 5 rows up the height)."""

FOAM: Final[ObjectSpec] = ObjectSpec(
    "foam",
    FOAM_CRATE,
    0.020,
    (0.93, 0.85, 0.55, 1.0),
    friction=1.2,
    solref=(0.02, 1.0),
    solref_friction=(0.004, 1.0),
    offset_xy=(0.001, -0.0015),
    jitter_xy=0.005,
    jitter_yaw=0.05,
)
"""The egg-crate piece (20 g) standing upright on its bottom edge beside the palm, flat back
toward it, bumps facing away.  Like the mug's handle bar, its lip (the bare 5.5 mm base) lies
where the curled fingers' hook between the proximal and distal phalanges closes: its end 1 mm
toward the fingertips of the grasp point (just short of the intermediate phalanges), 1.5 mm
toward the palm; the curled fingertips lie in the valley at the foot of the ridge where the
bumps begin.  Soft contacts (solref 0.02 s) in the normal direction; the friction against the
fingers uses 0.004 s, the other objects' contact time constant, because MuJoCo's friction is
as soft as its contact, and a 0.02 s friction lets the hooked lip creep out of the hook
through its open side (toward the wrist) while held.  Placement jitter +-5 mm, yaw +-0.05 rad
(+-2.9 deg).  A real piece this size weighs ~0.5 g (``FOAM_CRATE.volume``, 20 cm^3, at the
25 kg/m^3 of packaging polyurethane foam); 20 g makes the lift harder, not easier."""

# 4 mm up: all four fingers (13-67 mm above the hand's lowest point) hook the lip and the
# thumb closes on the piece from the wrist side (``tasks.hook``).
TASK: Final[TaskSpec] = hook_task(
    "foam_grasp", "approach the egg-crate foam piece from 100 mm above, hook it and lift it", FOAM, grasp_gap_m=0.004
)
