"""The hook grasp the cup, wire-ball and foam_grasp tasks share (pure).

The four fingers hook the object's handle (the mug's bar, the ball's nearest wire, the foam's
lip): MCP pitch 0, PIP fully curled (the coupled DIP follows), the thumb out of the way.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from hiro_msgs_py.joints import NUM_JOINTS
from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import ObjectSpec
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import POLICY_FULL_CURL_S, RailTiming, Synergy, TaskSpec, hand_shape

HOOK_SYNERGY: Final[Synergy] = Synergy(
    np.zeros(NUM_JOINTS),
    hand_shape(thumb=(0, 0, 0), index=(0, 0, 90), middle=(0, 0, 90), ring=(0, 0, 90), little=(0, 0, 90)),
)
"""Open hand to the hook: MCP pitch 0, PIP fully curled (the coupled DIP follows)."""

HOOK_CURL_S: Final[float] = 0.8 * POLICY_FULL_CURL_S
"""How long the wearer takes to curl a hook from open to 90 degrees, s, at a constant speed
(see ``VirtualWearer.closure``): just faster than a behaviour-cloning policy can follow
(``POLICY_FULL_CURL_S``, one 1-degree step per camera frame), even at the slowest seeded
timing (x1.15), so every frame of the curl is labelled a step.  A faster curl leaves the
policy only a few frames of the half-curled hook to learn from; a slow minimum-jerk start
labels the arrival frames (hand at the grasp height, fingers still open) mostly "no step"."""

HOOK_DWELL_S: Final[float] = 1.25 * POLICY_FULL_CURL_S + 1.0
"""Rail dwell of the hook tasks, s: long enough for a behaviour-cloning policy to curl the
hook fully (POLICY_FULL_CURL_S, with the wearer's own timing variation on top) and settle
1 s; a shorter dwell lifts a half-hooked object."""


def hook_task(name: str, description: str, obj: ObjectSpec, grasp_gap_m: float) -> TaskSpec:
    """A hook task: the hand starts ``APPROACH_HEIGHT_M`` above ``obj``, comes down to
    ``grasp_gap_m``, curls the hook (``HOOK_SYNERGY``) at a constant speed in ``HOOK_CURL_S``
    during a ``HOOK_DWELL_S`` dwell, lifts, and succeeds by the lift detector."""
    return TaskSpec(
        name,
        description,
        obj,
        APPROACH_HEIGHT_M,
        LiftDetector,
        RailTiming(grasp_gap_m=grasp_gap_m, dwell_s=HOOK_DWELL_S),
        HOOK_SYNERGY,
        hook=True,
        close_s=HOOK_CURL_S,
    )


__all__ = ["HOOK_CURL_S", "HOOK_DWELL_S", "HOOK_SYNERGY", "hook_task"]
