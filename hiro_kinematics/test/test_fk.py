"""Forward kinematics: hand-computed D-H products, batched == per-sample, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.errors import CouplingDomainError, JointInputError, JointLimitError
from hiro_kinematics.fk import finger_positions, fingertip_positions, fk_reference, forward_kinematics, link_frames
from hiro_msgs_py.joints import JOINT_INDEX

MIDDLE = 2  # finger index of the middle finger


def dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard D-H transform written out by hand (millimetres)."""
    ct, st_, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st_ * ca, st_ * sa, a * ct], [st_, ct * ca, -ct * sa, a * st_], [0, sa, ca, d], [0, 0, 0, 1]]
    )


def middle_table2(t1: float, t2: float, t3: float, t4: float) -> np.ndarray:
    """T_0^4 of paper Table 2 in millimetres: a = 13, 18, 17.5, 18; alpha1 = pi/2."""
    return dh(t1, 0, 13, math.pi / 2) @ dh(t2, 0, 18, 0) @ dh(t3, 0, 17.5, 0) @ dh(t4, 0, 18, 0)


def middle_q(roll: float, pitch: float, pip: float) -> np.ndarray:
    q = np.zeros(15)
    q[JOINT_INDEX["middle_mcp_roll"]] = roll
    q[JOINT_INDEX["middle_mcp_pitch"]] = pitch
    q[JOINT_INDEX["middle_pip"]] = pip
    return q


@pytest.mark.parametrize(
    ("roll", "pitch", "pip"),
    [(0, 0, 0), (0.2, 0.5, 0.7), (-0.3, 1.2, 0.1), (0.349, math.pi / 2, math.pi / 2), (-0.1, 0.0, 1.0)],
)
def test_middle_finger_equals_the_table_2_product(hand, roll, pitch, pip) -> None:
    middle = hand.finger("middle")
    assert middle.coupling is not None
    t = middle_table2(roll, pitch, pip, float(coupling_angle(middle.coupling, pip)))
    t[:3, 3] *= 1e-3  # mm -> m
    expected = middle.mount.matrix @ t
    poses = forward_kinematics(hand, middle_q(roll, pitch, pip))
    assert poses.positions[MIDDLE] == pytest.approx(expected[:3, 3], abs=1e-12)
    assert poses.rotations[MIDDLE] == pytest.approx(expected[:3, :3], abs=1e-12)


def test_hand_computed_middle_fingertip_in_its_base_frame(hand) -> None:
    middle = hand.finger("middle")
    # open: the whole finger along x0, 13 + 18 + 17.5 + 18 = 66.5 mm
    assert finger_positions(middle, np.zeros((1, 3)), mount=False)[0] == pytest.approx([0.0665, 0, 0], abs=1e-12)
    # MCP pitch 90 deg: the 13 mm roll link stays on x0, the rest points along +z0
    tip = finger_positions(middle, np.array([[0.0, math.pi / 2, 0.0]]), mount=False)[0]
    assert tip == pytest.approx([0.013, 0, 0.0535], abs=1e-12)
    # roll 90 deg (beyond the limits, geometry only): everything along +y0
    tip = finger_positions(middle, np.array([[math.pi / 2, 0.0, 0.0]]), mount=False)[0]
    assert tip == pytest.approx([0, 0.0665, 0], abs=1e-12)


def test_open_hand_points_fingers_forward_and_flexion_goes_palmar(hand) -> None:
    open_hand = fingertip_positions(hand, np.zeros(15))
    for i in range(1, 5):
        assert open_hand[i, 0] > hand.palm.size[0] / 2 + 0.04  # well beyond the palm's edge
    q = np.zeros(15)
    q[JOINT_INDEX["index_mcp_pitch"]] = 0.5
    assert fingertip_positions(hand, q)[1, 2] < -0.01  # toward the palmar side (-z)
    q = np.zeros(15)
    q[JOINT_INDEX["index_mcp_roll"]] = 0.3
    assert fingertip_positions(hand, q)[1, 1] < open_hand[1, 1]  # toward the little finger


def test_batched_equals_per_sample_and_the_pure_python_product(hand, rng, random_joints) -> None:
    q = random_joints(hand, rng, 200)
    batched = forward_kinematics(hand, q)
    assert batched.positions.shape == (200, 5, 3)
    assert batched.rotations.shape == (200, 5, 3, 3)
    for k in range(0, 200, 7):
        single = forward_kinematics(hand, q[k])
        assert single.positions.shape == (5, 3)
        np.testing.assert_allclose(single.positions, batched.positions[k], atol=1e-15)
        np.testing.assert_allclose(single.rotations, batched.rotations[k], atol=1e-15)
        ref = fk_reference(hand, q[k].tolist())
        np.testing.assert_allclose([p for p, _ in ref], batched.positions[k], atol=1e-14)
        np.testing.assert_allclose([r for _, r in ref], batched.rotations[k], atol=1e-14)


def test_chunked_batches_and_link_frames_agree(hand, rng, random_joints) -> None:
    q = random_joints(hand, rng, 40000)  # more than one internal chunk
    poses = forward_kinematics(hand, q)
    frames = link_frames(hand, q[-300:])
    for i, f in enumerate(hand.fingers):
        assert frames[f.name].shape == (300, len(f.dh) + 1, 4, 4)
        np.testing.assert_allclose(frames[f.name][:, -1, :3, 3], poses.positions[-300:, i], atol=1e-14)
        np.testing.assert_allclose(frames[f.name][:, -1, :3, :3], poses.rotations[-300:, i], atol=1e-14)
        np.testing.assert_allclose(frames[f.name][:, 0], np.broadcast_to(f.mount.matrix, (300, 4, 4)))
    np.testing.assert_allclose(fingertip_positions(hand, q), poses.positions, atol=0)


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float64, 15, elements=st.floats(0.0, 1.0)))
def test_rotations_are_proper_and_match_the_reference(hand, unit) -> None:
    q = hand.lower_limits + unit * (hand.upper_limits - hand.lower_limits)
    poses = forward_kinematics(hand, q)
    for rot in poses.rotations:
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)
    ref = fk_reference(hand, q.tolist())
    np.testing.assert_allclose([p for p, _ in ref], poses.positions, atol=1e-14)


def test_bad_input_raises_typed_errors_with_the_value(hand) -> None:
    q = np.zeros(15)
    with pytest.raises(JointInputError, match=r"\(14,\)"):
        forward_kinematics(hand, np.zeros(14))
    with pytest.raises(JointInputError, match="shape"):
        forward_kinematics(hand, np.zeros((2, 3, 15)))
    bad = q.copy()
    bad[JOINT_INDEX["ring_pip"]] = math.nan
    with pytest.raises(JointInputError, match="ring_pip = nan"):
        forward_kinematics(hand, bad)
    bad[JOINT_INDEX["ring_pip"]] = math.inf
    with pytest.raises(JointInputError, match="inf"):
        forward_kinematics(hand, bad)
    bad = q.copy()
    bad[JOINT_INDEX["thumb_mcp_pitch"]] = 1.7
    with pytest.raises(JointLimitError, match="thumb_mcp_pitch = 1.7"):
        forward_kinematics(hand, bad)
    with pytest.raises(JointInputError, match="not numbers"):
        forward_kinematics(hand, ["a"] * 15)
    # limits off: beyond-limit roll is fine, a PIP outside the coupling domain is not
    wide = q.copy()
    wide[JOINT_INDEX["middle_mcp_roll"]] = 1.5
    forward_kinematics(hand, wide, check_limits=False)
    wide[JOINT_INDEX["middle_pip"]] = -0.5
    with pytest.raises(CouplingDomainError, match="-0.5"):
        forward_kinematics(hand, wide, check_limits=False)


def test_default_model_is_used_when_none(hand) -> None:
    q = np.full(15, 0.2)
    np.testing.assert_allclose(fingertip_positions(None, q), fingertip_positions(hand, q))


def test_wide_angles_beyond_the_half_angle_path_match_the_reference(hand, rng) -> None:
    q = rng.uniform(hand.lower_limits, hand.upper_limits, size=(50, 15))
    q[:, 0::3] = rng.uniform(-3.0, 3.0, size=(50, 5))  # roll far beyond its limits
    q[:, 1::3] = rng.uniform(-2.5, 2.5, size=(50, 5))  # pitch too
    poses = forward_kinematics(hand, q, check_limits=False)
    for k in range(50):
        ref = fk_reference(hand, q[k].tolist())
        np.testing.assert_allclose([p for p, _ in ref], poses.positions[k], atol=1e-14)
        np.testing.assert_allclose([r for _, r in ref], poses.rotations[k], atol=1e-14)


def test_measured_states_within_the_margin_sit_on_the_limit_and_the_rest_are_still_rejected() -> None:
    from hiro_kinematics.fk import check_joints, clamp_measured
    from hiro_kinematics.hand_model import load_hand_model

    hand = load_hand_model()
    margin = math.radians(2.0)
    q = np.array(hand.lower_limits, dtype=np.float64)
    pip = JOINT_INDEX["little_pip"]
    q[pip] -= math.radians(0.073)  # a resting joint read just below its end stop
    clamped = clamp_measured(hand, q, margin)
    assert clamped[pip] == hand.lower_limits[pip]
    check_joints(hand, clamped)  # now a valid state
    far = q.copy()
    far[pip] = hand.lower_limits[pip] - math.radians(5.0)
    far[JOINT_INDEX["index_pip"]] = hand.upper_limits[JOINT_INDEX["index_pip"]] + math.radians(1.0)
    out = clamp_measured(hand, far, margin)
    assert out[pip] == far[pip]  # beyond the margin: unchanged, still rejected
    assert out[JOINT_INDEX["index_pip"]] == hand.upper_limits[JOINT_INDEX["index_pip"]]
    with pytest.raises(JointLimitError, match="little_pip"):
        check_joints(hand, out)
    nan = q.copy()
    nan[0] = float("nan")
    with pytest.raises(JointInputError):
        check_joints(hand, clamp_measured(hand, nan, margin))
    with pytest.raises(ValueError, match="margin"):
        clamp_measured(hand, q, -1.0)
