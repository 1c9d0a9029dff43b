"""Thumb opposition, Kapandji-style: can the thumb's pad meet a finger's pad (pure; no ROS).

A *pad* is the pulp of a distal phalanx: the point on the capsule's palmar surface
``PAD_BACK_FRACTION`` of the distal length back from the fingertip, with the outward surface
normal there.  Every D-H frame after the MCP roll has its flexion axis along z and its flexion
side along +y (rotating x about z moves it toward +y), so the pad is
``tip - f * a * x_tip + radius * y_tip`` and its normal ``y_tip``.

:func:`opposition` searches the joint limits of the thumb and of one finger (a grid, then a
local random search) for the smallest distance between the two pads while the pads face each
other (normals at most ``max_pad_angle`` away from antiparallel) and no link overlaps another
or the palm (the capsules of ``hiro_sim.hand_mjcf``, the fingers not involved at rest): the
two reachable pad sets meet when that distance is ~0 (pulp on pulp, a pose the printed hand
can take).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from hiro_kinematics.fk import finger_frames
from hiro_kinematics.hand_checks import rest_capsules, segment_box_distance, segment_segment_distance
from hiro_kinematics.hand_model import FingerModel, HandModel

PAD_BACK_FRACTION: Final[float] = 0.3
"""Where the pulp is: this fraction of the distal phalanx's length back from its tip."""
MAX_PAD_ANGLE_DEG: Final[float] = 45.0
"""Largest angle between the thumb pad's normal and the reversed finger pad's normal that
still counts as pulp-to-pulp contact."""
OPPOSED_FINGERS: Final[tuple[str, ...]] = ("index", "middle", "ring")
"""The fingers whose distal pads the thumb must reach (Kapandji stages 2-4; the little finger
is reported, not required)."""


@dataclass(frozen=True)
class Opposition:
    """The best thumb-to-finger pad contact found.

    ``distance`` (m) between the pad points; ``pad_angle_deg``: angle between the thumb pad's
    normal and the reversed finger pad's normal; ``thumb_q`` / ``finger_q``: the ``(3,)``
    actuated joints (mcp_roll, mcp_pitch, pip; radians) of the thumb and the finger there;
    ``thumb_pad`` / ``finger_pad``: the pad points (palm frame, m).
    """

    finger: str
    distance: float
    pad_angle_deg: float
    thumb_q: np.ndarray
    finger_q: np.ndarray
    thumb_pad: np.ndarray
    finger_pad: np.ndarray


def pads(finger: FingerModel, q3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pad points ``(N, 3)`` and unit outward normals ``(N, 3)`` of ``finger`` (palm frame)
    for its ``(N, 3)`` actuated joints (not validated)."""
    tip = finger_frames(finger, q3)[:, -1]
    rot, origin = tip[:, :3, :3], tip[:, :3, 3]
    back = PAD_BACK_FRACTION * finger.dh[-1].a
    radius = finger.links[-1].radius
    normal = rot[:, :, 1]
    return origin - back * rot[:, :, 0] + radius * normal, normal


def _limits(finger: FingerModel) -> tuple[np.ndarray, np.ndarray]:
    lims = finger.actuated_limits
    return np.array([lim.lower for lim in lims]), np.array([lim.upper for lim in lims])


def _grid(finger: FingerModel, n: int) -> np.ndarray:
    lo, hi = _limits(finger)
    axes = [np.linspace(lo[k], hi[k], n) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _segments(finger: FingerModel, q3: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Link axes ``(N, links, 3)`` start and end points, and radii ``(links,)``."""
    origins = finger_frames(finger, q3)[:, :, :3, 3]
    return origins[:, :-1], origins[:, 1:], np.array([link.radius for link in finger.links])


def _self_pairs(n: int) -> list[tuple[int, int]]:
    """Links of one finger that MuJoCo lets collide (not parent and child)."""
    return [(i, j) for i in range(n) for j in range(i + 2, n)]


def _penetration(hand: HandModel, finger: FingerModel, q3: np.ndarray, target: str) -> np.ndarray:
    """Summed overlap (m) of ``finger``'s capsules at ``q3`` with the palm (its phalanges),
    with each other (not parent and child) and with the fingers other than the thumb and
    ``target`` at rest."""
    a, b, r = _segments(finger, q3)
    half = np.asarray(hand.palm.size) / 2.0
    depth: np.ndarray = np.maximum(r[1:] - segment_box_distance(a[:, 1:], b[:, 1:], half), 0.0).sum(axis=1)
    for i, j in _self_pairs(len(r)):
        depth += np.maximum(r[i] + r[j] - segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j]), 0.0)
    for other in hand.fingers:
        if other.name in ("thumb", target) or other is finger:
            continue
        for _, ra, rb, rr in rest_capsules(other):
            gap = segment_segment_distance(a, b, ra[None, None, :], rb[None, None, :]) - r - rr
            depth += np.maximum(-gap, 0.0).sum(axis=1)
    return depth


def _cross_penetration(thumb: FingerModel, other: FingerModel, qt: np.ndarray, qf: np.ndarray) -> np.ndarray:
    """Summed overlap (m) of the thumb's capsules with ``other``'s, except distal on distal
    (the pads' own contact)."""
    at, bt, rt = _segments(thumb, qt)
    af, bf, rf = _segments(other, qf)
    depth = np.zeros(qt.shape[0])
    for i in range(len(rt)):
        for j in range(len(rf)):
            if i == len(rt) - 1 and j == len(rf) - 1:
                continue
            gap = segment_segment_distance(at[:, i], bt[:, i], af[:, j], bf[:, j]) - rt[i] - rf[j]
            depth += np.maximum(-gap, 0.0)
    return depth


def _distal_in_palm(hand: HandModel, finger: FingerModel, q3: np.ndarray) -> np.ndarray:
    """Overlap (m) of ``finger``'s distal capsule with the palm."""
    a, b, r = _segments(finger, q3)
    half = np.asarray(hand.palm.size) / 2.0
    return np.asarray(np.maximum(r[-1] - segment_box_distance(a[:, -1], b[:, -1], half), 0.0))


def _cost(
    hand: HandModel,
    thumb: FingerModel,
    other: FingerModel,
    qt: np.ndarray,
    qf: np.ndarray,
    cos_max: float,
    collision_free: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pad distance plus penalties (1 m per unit of cosine where the pads do not face each
    other, 1 m per m of overlap between links or with the palm); returns (cost, distance,
    facing)."""
    pt, nt = pads(thumb, qt)
    pf, nf = pads(other, qf)
    dist = np.linalg.norm(pt - pf, axis=1)
    facing = -np.einsum("ij,ij->i", nt, nf)
    if collision_free:
        overlap = (
            _penetration(hand, thumb, qt, other.name)
            + _penetration(hand, other, qf, other.name)
            + _cross_penetration(thumb, other, qt, qf)
        )
    else:
        overlap = _distal_in_palm(hand, thumb, qt) + _distal_in_palm(hand, other, qf)
    return dist + np.maximum(0.0, cos_max - facing) + overlap, dist, facing


def opposition(
    hand: HandModel,
    finger: str,
    *,
    grid: int = 9,
    starts: int = 6,
    iterations: int = 60,
    max_pad_angle_deg: float = MAX_PAD_ANGLE_DEG,
    collision_free: bool = False,
    seed: int = 0,
) -> Opposition:
    """The closest facing pad-to-pad approach of the thumb and ``finger`` within the limits.

    ``grid`` values per joint (``grid**3`` configurations per finger, all pairs compared;
    there without the thumb-finger overlap), then from the ``starts`` best pairs a random
    local search of ``iterations`` rounds of 128 trials each, with a step that shrinks from a
    tenth of each joint's range.
    ``collision_free``: every overlap counts (see the module doc); otherwise only the distal
    phalanges' overlap with the palm.
    """
    if grid < 2 or starts < 1 or iterations < 0:
        raise ValueError(f"need grid >= 2, starts >= 1, iterations >= 0; got {grid}, {starts}, {iterations}")
    thumb, other = hand.finger("thumb"), hand.finger(finger)
    if other is thumb:
        raise ValueError("the thumb cannot oppose itself")
    cos_max = math.cos(math.radians(max_pad_angle_deg))
    gt, gf = _grid(thumb, grid), _grid(other, grid)
    pt, nt = pads(thumb, gt)
    pf, nf = pads(other, gf)
    dist = np.linalg.norm(pt[:, None, :] - pf[None, :, :], axis=2)
    facing = -(nt @ nf.T)
    # per-configuration overlaps on the grid; the thumb-finger overlap in the refinement
    if collision_free:
        alone = _penetration(hand, thumb, gt, other.name)[:, None] + _penetration(hand, other, gf, other.name)[None, :]
    else:
        alone = _distal_in_palm(hand, thumb, gt)[:, None] + _distal_in_palm(hand, other, gf)[None, :]
    cost = dist + np.maximum(0.0, cos_max - facing) + alone
    best = np.argsort(cost, axis=None)[:starts]
    it, jf = np.unravel_index(best, cost.shape)
    lo = np.concatenate(_limits(thumb)[0:1] + _limits(other)[0:1])
    hi = np.concatenate(_limits(thumb)[1:2] + _limits(other)[1:2])
    rng = np.random.default_rng(seed)
    winner: tuple[float, np.ndarray] | None = None
    for i, j in zip(it, jf, strict=True):
        x = np.concatenate([gt[i], gf[j]])
        fx = float(cost[i, j])
        step = 0.1 * (hi - lo)
        for _ in range(iterations):
            trials = np.clip(x + rng.normal(size=(128, 6)) * step, lo, hi)
            c, _, _ = _cost(hand, thumb, other, trials[:, :3], trials[:, 3:], cos_max, collision_free)
            k = int(np.argmin(c))
            if c[k] < fx:
                x, fx = trials[k], float(c[k])
            else:
                step = step * 0.7
        if winner is None or fx < winner[0]:
            winner = (fx, x)
    assert winner is not None
    x = winner[1]
    _, d, f = _cost(hand, thumb, other, x[None, :3], x[None, 3:], cos_max, collision_free)
    tp, _ = pads(thumb, x[None, :3])
    fp, _ = pads(other, x[None, 3:])
    return Opposition(
        finger=finger,
        distance=float(d[0]),
        pad_angle_deg=math.degrees(math.acos(max(-1.0, min(1.0, float(f[0]))))),
        thumb_q=x[:3].copy(),
        finger_q=x[3:].copy(),
        thumb_pad=tp[0],
        finger_pad=fp[0],
    )
