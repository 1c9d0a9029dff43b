"""The opposable thumb: its pad meets the distal pads of index, middle and ring (Kapandji),
and it clears the palm and the fingers with the hand open."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from hiro_kinematics.fk import finger_frames, link_frames
from hiro_kinematics.hand_checks import rest_capsules, segment_box_distance, segment_segment_distance
from hiro_kinematics.hand_model import hand_model_from_dict
from hiro_kinematics.opposition import MAX_PAD_ANGLE_DEG, OPPOSED_FINGERS, PAD_BACK_FRACTION, opposition, pads
from hiro_msgs_py.joints import FINGER_NAMES

SOURCE_YAML = Path(__file__).resolve().parent.parent / "config" / "hand.yaml"
CONTACT_TOLERANCE_M = 1e-3


def _full(hand, finger: str, thumb_q: np.ndarray, finger_q: np.ndarray) -> np.ndarray:
    q = np.zeros(15)
    q[0:3] = thumb_q
    k = FINGER_NAMES.index(finger)
    q[3 * k : 3 * k + 3] = finger_q
    return q


def _pad_from_frames(hand, name: str, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pad recomputed from link_frames (the checked, whole-hand FK path)."""
    f = hand.finger(name)
    tip = frames[-1]
    return tip[:3, 3] - PAD_BACK_FRACTION * f.dh[-1].a * tip[:3, 0] + f.links[-1].radius * tip[:3, 1], tip[:3, 1]


@pytest.mark.parametrize("finger", OPPOSED_FINGERS)
def test_thumb_pad_touches_the_distal_pad(hand, finger: str) -> None:
    result = opposition(hand, finger)
    assert result.distance <= CONTACT_TOLERANCE_M, result
    assert result.pad_angle_deg <= MAX_PAD_ANGLE_DEG + 1e-9
    # the same contact from the whole-hand FK, with the joint limits checked
    q = _full(hand, finger, result.thumb_q, result.finger_q)
    frames = link_frames(hand, q)
    thumb_pad, thumb_n = _pad_from_frames(hand, "thumb", frames["thumb"])
    finger_pad, finger_n = _pad_from_frames(hand, finger, frames[finger])
    assert np.linalg.norm(thumb_pad - finger_pad) <= CONTACT_TOLERANCE_M
    assert float(thumb_n @ finger_n) <= -math.cos(math.radians(MAX_PAD_ANGLE_DEG)) + 1e-9
    # the contact is in front of the palm (palmar side), not through it
    assert thumb_pad[2] < -hand.palm.size[2] / 2.0


def test_the_search_finds_no_contact_for_a_thumb_that_curls_under_the_palm(hand) -> None:
    """The former mount (rpy [135, 0, 45] on the palm's radial edge) cannot oppose: the search
    is not a formality."""
    data = yaml.safe_load(SOURCE_YAML.read_text())
    thumb = data["fingers"]["thumb"]
    thumb["mount"] = {"xyz": [0.0, 0.04, -0.01], "rpy_deg": [135.0, 0.0, 45.0]}
    thumb["dh"] = [[0.013, 90.0, 0.0, 0.0], [0.020, 0.0, 0.0, 0.0], [0.018, 0.0, 0.0, 0.0]]
    old = hand_model_from_dict(data)
    assert opposition(old, "index").distance > 0.005
    assert opposition(old, "ring").distance > 0.02


def test_pads_lie_on_the_distal_capsule_surface(hand) -> None:
    rng = np.random.default_rng(3)
    for f in hand.fingers:
        lo = [lim.lower for lim in f.actuated_limits]
        hi = [lim.upper for lim in f.actuated_limits]
        q = rng.uniform(lo, hi, size=(20, 3))
        points, normals = pads(f, q)
        assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
        distal = finger_frames(f, q)[:, -2:, :3, 3]  # start and end of the distal axis
        for p, (a, b) in zip(points, distal, strict=True):
            t = float((p - a) @ (b - a) / ((b - a) @ (b - a)))
            assert t == pytest.approx(1.0 - PAD_BACK_FRACTION)
            assert np.linalg.norm(p - (a + t * (b - a))) == pytest.approx(f.links[-1].radius, abs=1e-12)


def test_thumb_clears_the_palm_and_the_fingers_at_rest(hand) -> None:
    half = np.asarray(hand.palm.size) / 2.0
    thumb = rest_capsules(hand.finger("thumb"))
    for _, a, b, radius in thumb[1:]:
        assert segment_box_distance(a, b, half) - radius > 0.001
    for other in hand.fingers[1:]:
        for _, a1, b1, r1 in thumb:
            for _, a2, b2, r2 in rest_capsules(other):
                assert segment_segment_distance(a1, b1, a2, b2) - r1 - r2 > 0.001
    # open hand: the thumb tip points away from the fingers (radially) and toward the palmar side
    tip = link_frames(hand, np.zeros(15))["thumb"][-1, :3, 3]
    assert tip[1] > hand.palm.size[1] / 2.0
    assert tip[2] < 0.0


def test_distance_helpers_against_known_cases() -> None:
    half = np.array([0.01, 0.01, 0.01])
    assert segment_box_distance(np.array([0.02, 0.0, 0.0]), np.array([0.03, 0.0, 0.0]), half) == pytest.approx(0.01)
    assert segment_box_distance(np.array([-0.05, 0.0, 0.0]), np.array([0.05, 0.0, 0.0]), half) == 0.0
    corner = segment_box_distance(np.array([0.02, 0.02, -0.1]), np.array([0.02, 0.02, 0.1]), half)
    assert corner == pytest.approx(math.hypot(0.01, 0.01))
    o, x, y = np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    assert segment_segment_distance(o, x, o + 0.5 * x + y - 0.3 * np.array([0, 0, 1.0]), o + 0.5 * x + 2 * y) == (
        pytest.approx(math.hypot(1.0, 0.3))
    )
    assert segment_segment_distance(o, x, o + 2 * x, o + 3 * x) == pytest.approx(1.0)
    assert segment_segment_distance(o - y + 0.5 * x, o + y + 0.5 * x, o, x) == 0.0


def test_opposition_rejects_bad_arguments(hand) -> None:
    with pytest.raises(ValueError, match="grid >= 2"):
        opposition(hand, "index", grid=1)
    with pytest.raises(ValueError, match="itself"):
        opposition(hand, "thumb")
    with pytest.raises(Exception, match="unknown finger"):
        opposition(hand, "sixth")


def test_a_copy_of_the_description_gives_the_same_contact(hand) -> None:
    data = copy.deepcopy(yaml.safe_load(SOURCE_YAML.read_text()))
    again = hand_model_from_dict(data)
    a, b = opposition(hand, "middle"), opposition(again, "middle")
    assert a.distance == pytest.approx(b.distance, abs=1e-12)
    assert np.allclose(a.thumb_q, b.thumb_q)
