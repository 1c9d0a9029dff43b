"""faucet: approach the faucet, and unscrew (rotate) its cross handle with the little finger."""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from hiro_msgs_py.joints import NUM_JOINTS
from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import Faucet, ObjectSpec
from hiro_sim.success import JointAngleDetector
from hiro_sim.tasks.spec import RailTiming, Sweep, Synergy, TaskSpec

FAUCET: Final[ObjectSpec] = ObjectSpec(
    "faucet",
    Faucet(lever_half=0.040, lever_half_width=0.008, base_radius=0.025, base_half_height=0.040, hub_radius=0.005),
    0.10,
    (0.75, 0.75, 0.78, 1.0),
    friction=1.2,
    offset_xy=(-0.016, 0.0165),
    jitter_xy=0.006,
    jitter_yaw=math.radians(20.0),
)
"""A cross handle (80 mm across, 16 mm square bars: a cast cross-handle tap's size, 60-80 mm)
on a 5 mm spindle above an 80 mm valve body; 100 g (a brass handle this size: 80-120 g).  Placed
(offset from the grasp point) beside the little finger, ~68 mm from its MCP, clear of the open
hand: the descent does not touch it, and the little finger, at the levers' height, strokes a
lever round from the far side (``TASK.sweep``)."""

FAUCET_BASELINE_MARGIN_S: Final[float] = 0.5
"""Extra wait after the slowest descent before the faucet detector takes its reference angle
(covers the wearer node's ``settle_s`` between ``select_task`` and its first rail command)."""


def faucet_detector() -> JointAngleDetector:
    """The faucet's detector: 45 deg in the unscrewing direction, counted from the handle's
    angle when the hand has come down to it (the descent's own nudge does not count)."""
    from hiro_sim.rail_profile import latest_dwell_start  # lazy: rail_profile imports the registry

    return JointAngleDetector(baseline_after_s=latest_dwell_start(TASK) + FAUCET_BASELINE_MARGIN_S)


# Down until the little finger is at the cross handle's levers (89 mm: the lever centre 102 mm
# above the table minus the little finger's 13 mm above the hand's lowest point); unscrew
# during the dwell, no lift.  The hand stays open; the little finger (at the levers' height)
# strokes the cross handle round from the far side: curl (PIP), raise the curled finger (MCP),
# uncurl beyond a lever (PIP), then the push: extend the MCP so the finger's back sweeps that
# lever toward the wrist, which turns the handle the unscrewing way (+z).  Curled, the finger
# passes inside the levers.
TASK: Final[TaskSpec] = TaskSpec(
    "faucet",
    "approach the faucet, grasp its handle and unscrew (rotate) it",
    FAUCET,
    APPROACH_HEIGHT_M,
    faucet_detector,
    RailTiming(grasp_gap_m=0.089, dwell_s=8.0, lift_m=0.0, hold_s=1.0),
    Synergy(np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS)),
    sweep=Sweep(("little",), ((0.0, 0.0, 90.0), (0.0, 90.0, 90.0), (0.0, 90.0, 0.0)), phase="unscrewing", cycles=4),
)
