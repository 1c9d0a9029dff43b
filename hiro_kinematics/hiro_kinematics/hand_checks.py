"""Whole-hand consistency of a hand description at rest (pure; no ROS imports).

A description whose parts overlap with the hand open (every joint 0) is not a hand that can
be printed: :func:`check_rest_clearance` refuses it, naming the key of the finger that is
wrong.  The links are the capsules a simulator builds (``hiro_sim.hand_mjcf``): link ``k`` of
a finger runs from D-H frame ``k`` to frame ``k + 1`` with the link's radius; the palm is its
box.  Checked at rest:

* every link after the knuckle (the phalanges) stays out of the palm box (the knuckle is the
  MCP joint housing, seated on the palm, so it may overlap it);
* links of different fingers do not overlap.
"""

from __future__ import annotations

import itertools

import numpy as np

from hiro_kinematics.errors import HandModelError
from hiro_kinematics.fk import finger_frames
from hiro_kinematics.hand_model import FingerModel, HandModel

_TERNARY_STEPS = 60


def point_box_distance(points: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance (m) of ``(N, 3)`` points to an axis-aligned box of half extents ``half``
    centred at the origin (0 inside)."""
    return np.asarray(np.linalg.norm(np.maximum(np.abs(points) - half, 0.0), axis=-1))


def segment_box_distance(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance (m) from segments ``a``-``b`` (``(..., 3)`` each) to the origin-centred box
    ``half`` (0 where they meet).  The distance to a convex set is convex along a segment:
    ternary search, vectorised over the segments."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    lo, hi = np.zeros(a.shape[:-1]), np.ones(a.shape[:-1])
    d = b - a
    for _ in range(_TERNARY_STEPS):
        m1, m2 = lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0
        f1 = point_box_distance(a + d * m1[..., None], half)
        f2 = point_box_distance(a + d * m2[..., None], half)
        left = f1 <= f2
        hi, lo = np.where(left, m2, hi), np.where(left, lo, m1)
    return point_box_distance(a + d * (0.5 * (lo + hi))[..., None], half)


def segment_segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Closest distance (m) between segments ``p1``-``q1`` and ``p2``-``q2`` (``(..., 3)``
    each, of non-zero length; Ericson, Real-Time Collision Detection, 5.1.9), vectorised."""
    p1, q1, p2, q2 = (np.asarray(v, dtype=np.float64) for v in (p1, q1, p2, q2))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = np.einsum("...i,...i", d1, d1), np.einsum("...i,...i", d2, d2)
    b, c, f = np.einsum("...i,...i", d1, d2), np.einsum("...i,...i", d1, r), np.einsum("...i,...i", d2, r)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-18 * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.linalg.norm(p1 + d1 * s[..., None] - (p2 + d2 * t[..., None]), axis=-1))


def rest_capsules(finger: FingerModel) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """``(link name, start, end, radius)`` of each link of ``finger`` at rest, palm frame."""
    frames = finger_frames(finger, np.zeros((1, 3)))[0]
    return [(link.name, frames[k, :3, 3], frames[k + 1, :3, 3], link.radius) for k, link in enumerate(finger.links)]


def check_rest_clearance(hand: HandModel) -> None:
    """HandModelError (naming ``fingers.<name>`` and the overlap in mm) if, with every joint
    at 0, a phalanx enters the palm or links of two fingers overlap."""
    half = np.asarray(hand.palm.size) / 2.0
    capsules = {f.name: rest_capsules(f) for f in hand.fingers}
    for name, links in capsules.items():
        for link, a, b, radius in links[1:]:
            gap = float(segment_box_distance(a, b, half)) - radius
            if gap < 0.0:
                raise HandModelError(
                    f"fingers.{name}: the {link} link intersects the palm at rest by {-gap * 1e3:.2f} mm "
                    f"(check fingers.{name}.mount and the palm size)"
                )
    for (n1, links1), (n2, links2) in itertools.combinations(capsules.items(), 2):
        for (l1, a1, b1, r1), (l2, a2, b2, r2) in itertools.product(links1, links2):
            gap = float(segment_segment_distance(a1, b1, a2, b2)) - r1 - r2
            if gap < 0.0:
                raise HandModelError(
                    f"fingers.{n1}: the {l1} link intersects {l2} of fingers.{n2} at rest by "
                    f"{-gap * 1e3:.2f} mm (check fingers.{n1}.mount and fingers.{n2}.mount)"
                )
