"""The HIRO Hand's joints: names, canonical order and units.

This module is the single source of truth for which joints exist and in which order every
array in the project stores them. Units follow REP-103: radians, metres, seconds.

The hand has five fingers, each with three actuated (measured and commanded) joints:

* ``<finger>_mcp_roll``  -- metacarpophalangeal ab/adduction, driven by the difference of the
  left and right MCP wires;
* ``<finger>_mcp_pitch`` -- metacarpophalangeal flexion, driven by their common pull;
* ``<finger>_pip``       -- proximal interphalangeal flexion, driven by the PIP wire.

The distal joints (``<finger>_dip``) are passive: the coupling wire ties each one to its PIP
through theta_4 = lambda(theta_3) (paper Eq. 1).  They are derived, never measured or commanded.
The thumb has no intermediate phalanx and therefore no DIP joint: its ``thumb_pip`` is the
interphalangeal joint that bends the distal phalanx directly.

Canonical order is finger-major (thumb, index, middle, ring, little), and within a finger
(mcp_roll, mcp_pitch, pip).  Arrays of joint values are ``(15,)`` or ``(N, 15)`` in this order.
"""

from __future__ import annotations

import math
from typing import Final

FINGER_NAMES: Final[tuple[str, ...]] = ("thumb", "index", "middle", "ring", "little")
"""The five fingers, in canonical order."""

FINGER_JOINT_TYPES: Final[tuple[str, ...]] = ("mcp_roll", "mcp_pitch", "pip")
"""The actuated joints of one finger, in canonical order."""

FINGERS_WITH_DIP: Final[tuple[str, ...]] = ("index", "middle", "ring", "little")
"""Fingers with an intermediate phalanx and so a coupled (passive) DIP joint."""

JOINT_NAMES: Final[tuple[str, ...]] = tuple(
    f"{finger}_{joint}" for finger in FINGER_NAMES for joint in FINGER_JOINT_TYPES
)
"""The 15 actuated joints in canonical order."""

NUM_JOINTS: Final[int] = len(JOINT_NAMES)
NUM_FINGERS: Final[int] = len(FINGER_NAMES)
JOINTS_PER_FINGER: Final[int] = len(FINGER_JOINT_TYPES)

DIP_JOINT_NAMES: Final[tuple[str, ...]] = tuple(f"{finger}_dip" for finger in FINGERS_WITH_DIP)
"""The passive, coupled DIP joints (derived from their PIP, never commanded)."""

JOINT_INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(JOINT_NAMES)}
"""Name -> position in the canonical order."""

JOINT_STEP_RAD: Final[float] = math.radians(1.0)
"""One behaviour-cloning step: a '1' in a joint-step command raises that joint's target by 1 degree."""


def joint_name(finger: str, joint: str) -> str:
    """Return the canonical name of ``joint`` (one of FINGER_JOINT_TYPES) of ``finger``."""
    if finger not in FINGER_NAMES:
        raise ValueError(f"unknown finger {finger!r}; expected one of {FINGER_NAMES}")
    if joint not in FINGER_JOINT_TYPES:
        raise ValueError(f"unknown joint type {joint!r}; expected one of {FINGER_JOINT_TYPES}")
    return f"{finger}_{joint}"


def finger_joint_indices(finger: str) -> tuple[int, int, int]:
    """Indices of ``finger``'s (mcp_roll, mcp_pitch, pip) in the canonical order."""
    base = JOINTS_PER_FINGER * FINGER_NAMES.index(finger) if finger in FINGER_NAMES else -1
    if base < 0:
        raise ValueError(f"unknown finger {finger!r}; expected one of {FINGER_NAMES}")
    return (base, base + 1, base + 2)
