"""Where things sit in a scene (pure): the hand on the rail, the table, the task's object.

World frame: z up, metres.  The palm hangs below the rail carriage (``PALM_BELOW_CARRIAGE``)
turned by ``PALM_MOUNT_ROT``; rail = 0 puts the open hand's lowest point on the table top; the
object's grasped feature sits at the hand's grasp point plus the object's ``offset_xy``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.hand_model import HandModel
from hiro_sim.errors import ModelBuildError
from hiro_sim.rig_setup import RAIL_TRAVEL_M, TABLE_TOP_Z
from hiro_sim.tasks import TaskSpec

PALM_BELOW_CARRIAGE: Final[float] = 0.04
"""Length of the base connector between the rail carriage and the back of the palm, m."""

PALM_MOUNT_ROT: Final[np.ndarray] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""Orientation of the palm frame in the carriage (= world) frame: fingers point along world
+x (horizontal), the thumb side (+y palm) up, the palmar surface (-z palm) faces world +y.
The pitch axes are vertical, so the fingers close around upright objects (cup, bottle)
standing beside the palm as the hand comes down the rail."""

OBJECT_PALM_GAP: Final[float] = 0.003
"""Gap between the palmar surface and the object's nearest side at the nominal pose, m."""


def hand_points(hand: HandModel, q15: Sequence[float] | np.ndarray) -> np.ndarray:
    """``(K, 4)`` joint origins and fingertips (palm frame, m) with the link radius, at ``q15``.

    DIP angles follow lambda exactly.  Used to place the hand above the objects.
    """
    q15 = np.asarray(q15, dtype=np.float64)
    out = []
    for fi, finger in enumerate(hand.fingers):
        q = list(q15[3 * fi : 3 * fi + 3])
        if finger.coupling is not None:
            q.append(float(coupling_angle(finger.coupling, np.array([q[2]]))[0]))
        t = finger.mount.matrix
        for row, link, qi in zip(finger.dh, finger.links, q, strict=True):
            out.append([*t[:3, 3], link.radius])
            t = t @ row.matrix(qi)
            out.append([*t[:3, 3], link.radius])
    return np.array(out)


def hand_lowest_z(hand: HandModel) -> float:
    """Lowest point of the open hand (home pose) below the palm origin in the WORLD frame of a
    scene (the palm mounted with ``PALM_MOUNT_ROT``), m (negative: below)."""
    pts = hand_points(hand, hand.home)
    z = pts[:, :3] @ PALM_MOUNT_ROT[2] - pts[:, 3]
    half = np.asarray(hand.palm.size) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    return float(min(z.min(), (corners @ PALM_MOUNT_ROT[2]).min()))


def grasp_point(hand: HandModel, reach: float) -> np.ndarray:
    """``(3,)`` palm-frame point where an object of half-size ``reach`` (m, toward the palm)
    is centred: halfway along the proximal phalanges (x: mean over the four fingers at the
    open pose), on the palm's centre line (y), just off the fingers' palmar side (z), so that
    the flexing fingers close on it."""
    xs, zs, radii = [], [], []
    for finger in hand.fingers:
        radii.append(max(link.radius for link in finger.links))
        if finger.coupling is None:
            continue
        t = finger.mount.matrix @ finger.dh[0].matrix(0.0)
        half = t @ np.array([finger.dh[1].a / 2.0, 0.0, 0.0, 1.0])
        xs.append(half[0])
        zs.append(half[2])
    z = min(zs) - (max(radii) + reach + OBJECT_PALM_GAP)
    return np.array([float(np.mean(xs)), 0.0, float(z)])


@dataclass(frozen=True)
class SceneLayout:
    """Where things sit in a scene (world frame, m): derived from the hand and the task.

    ``rail_base_z``: the carriage at rail 0.  ``table_xy``: the table's centre.
    ``object_pos``: the object's placement (its body origin at the nominal pose).
    ``tracked_pos``: where the tracked object body (``task/object_pose``) sits at the nominal
    pose.  ``rail_start``: the rail at the episode start.
    """

    rail_base_z: float
    table_xy: tuple[float, float]
    object_pos: tuple[float, float, float]
    rail_start: float
    tracked_pos: tuple[float, float, float]

    @staticmethod
    def for_task(hand: HandModel, task: TaskSpec) -> SceneLayout:
        # rail = 0 puts the open hand's lowest point on the table top: the rail coordinate is
        # the gap between the open hand and the table.
        palm_z_at_zero = TABLE_TOP_Z - hand_lowest_z(hand)
        rail_base_z = palm_z_at_zero + PALM_BELOW_CARRIAGE
        g = PALM_MOUNT_ROT @ grasp_point(hand, task.obj.geometry.reach)
        ox, oy = task.obj.offset_xy
        # The grasped feature (offset_xy places it) relative to the body origin, turned by yaw.
        fx, fy = task.obj.geometry.grasped_feature
        c, s = math.cos(task.obj.yaw), math.sin(task.obj.yaw)
        ox, oy = ox - (c * fx - s * fy), oy - (s * fx + c * fy)
        z = TABLE_TOP_Z + task.obj.geometry.rest_z
        rail_start = task.obj.height + task.start_height
        if not 0.0 <= rail_start <= RAIL_TRAVEL_M:
            raise ModelBuildError(
                f"task {task.name}: start rail position {rail_start} m is outside the travel [0, {RAIL_TRAVEL_M}]"
            )
        pos = (float(g[0] + ox), float(g[1] + oy), z)
        tracked = tuple(p + d for p, d in zip(pos, task.obj.geometry.tracked_offset, strict=True))
        return SceneLayout(
            rail_base_z, (float(g[0]), float(g[1])), pos, rail_start, (tracked[0], tracked[1], tracked[2])
        )
