"""The hook grasp with thumb opposition the cup, wire-ball and foam_grasp tasks share (pure).

The four fingers hook the object's handle (the mug's handle bar, the ball's nearest wire, the
foam's lip) as a person's fingers hook a handle through the glove: MCP pitch slightly flexed
(``HOOK_MCP_PITCH_DEG``), PIP fully curled (the coupled DIP follows).  The thumb opposes them:
it flexes across the palm onto the hooked part from the wrist side (``HOOK_THUMB``), closing
the hook's open side, so the handle cannot slide out of the curled fingers toward the wrist
(without it the curl pushes a 8 mm handle bar or a wire out of the hook: measured 0 of 10
wire-ball lifts, docs/design.md "The paper's objects").  The fingers close to their limits
whatever they feel (the glove's force limit bounds the squeeze); the thumb stops where it
meets the object and presses ``WearerConfig.squeeze_rad`` further.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from hiro_msgs_py.joints import NUM_JOINTS
from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import ObjectSpec
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import POLICY_FULL_CURL_S, RailTiming, Synergy, TaskSpec, hand_shape

HOOK_MCP_PITCH_DEG: Final[float] = 10.0
"""MCP flexion of the hooking fingers, deg: a person's hook grip flexes the knuckles a little;
more lifts the curled fingertips off a thin handle's far side."""

HOOK_THUMB: Final[tuple[float, float, float]] = (0.0, 30.0, 45.0)
"""The opposing thumb's ``(roll, pitch, pip)``, deg: flexed across the palm, its tip down onto
the hooked part at the index and middle fingers' proximal phalanges (``hiro_kinematics``
FK of the opposable thumb: tip 59 mm above the open hand's lowest point, 67 mm along the
fingers)."""

_HOOK = (0.0, HOOK_MCP_PITCH_DEG, 90.0)
HOOK_SYNERGY: Final[Synergy] = Synergy(
    np.zeros(NUM_JOINTS), hand_shape(thumb=HOOK_THUMB, index=_HOOK, middle=_HOOK, ring=_HOOK, little=_HOOK)
)
"""Open hand to the hook: the fingers' MCPs flexed ``HOOK_MCP_PITCH_DEG``, PIPs fully curled
(the coupled DIP follows), the thumb opposing (``HOOK_THUMB``)."""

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


def hook_task(
    name: str, description: str, obj: ObjectSpec, grasp_gap_m: float, thumb: tuple[float, float, float] = HOOK_THUMB
) -> TaskSpec:
    """A hook task: the hand starts ``APPROACH_HEIGHT_M`` above ``obj``, comes down to
    ``grasp_gap_m``, curls the hook (``HOOK_SYNERGY``, the thumb toward ``thumb``, its
    ``(roll, pitch, pip)`` in deg) at a constant speed in ``HOOK_CURL_S`` during a
    ``HOOK_DWELL_S`` dwell, lifts, and succeeds by the lift detector."""
    synergy = HOOK_SYNERGY
    if thumb != HOOK_THUMB:
        close = HOOK_SYNERGY.close.copy()
        close[:3] = np.radians(thumb)
        synergy = Synergy(HOOK_SYNERGY.open, close)
    return TaskSpec(
        name,
        description,
        obj,
        APPROACH_HEIGHT_M,
        LiftDetector,
        RailTiming(grasp_gap_m=grasp_gap_m, dwell_s=HOOK_DWELL_S),
        synergy,
        hook=True,
        close_s=HOOK_CURL_S,
    )


__all__ = ["HOOK_CURL_S", "HOOK_DWELL_S", "HOOK_MCP_PITCH_DEG", "HOOK_SYNERGY", "HOOK_THUMB", "hook_task"]
