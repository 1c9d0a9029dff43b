"""Jacobian and damped-least-squares IK: FK(IK(p)) ~ p, limits, unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiro_kinematics.errors import JointLimitError, TargetError, UnreachableTargetError
from hiro_kinematics.fk import finger_positions, fingertip_positions
from hiro_kinematics.ik import IKOptions, finger_jacobian, hand_jacobian, solve_finger_ik, solve_hand_ik
from hiro_msgs_py.joints import FINGER_NAMES


def finger_box(finger):
    lo = np.array([lim.lower for lim in finger.actuated_limits])
    hi = np.array([lim.upper for lim in finger.actuated_limits])
    return lo, hi


@pytest.mark.parametrize("name", FINGER_NAMES)
def test_jacobian_matches_finite_differences(hand, rng, name) -> None:
    finger = hand.finger(name)
    lo, hi = finger_box(finger)
    q = rng.uniform(lo + 0.01, hi - 0.01, (20, 3))
    h = 1e-7
    fd = np.stack(
        [(finger_positions(finger, q + h * e) - finger_positions(finger, q - h * e)) / (2 * h) for e in np.eye(3)],
        axis=2,
    )
    np.testing.assert_allclose(finger_jacobian(finger, q), fd, atol=1e-8)


def test_hand_jacobian_blocks(hand, rng, random_joints) -> None:
    q = random_joints(hand, rng, 4)
    jac = hand_jacobian(hand, q)
    assert jac.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(jac[:, 3], finger_jacobian(hand.finger("ring"), q[:, 9:12]))


@pytest.mark.parametrize("name", FINGER_NAMES)
def test_fk_of_ik_is_within_a_tenth_of_a_millimetre(hand, rng, name) -> None:
    finger = hand.finger(name)
    lo, hi = finger_box(finger)
    q = rng.uniform(lo, hi, (300, 3))
    q[:30, 1:] = 0.0  # open finger: a singular configuration on the limits
    q[30:60, 0] = hi[0]  # roll at its limit
    targets = finger_positions(finger, q)
    result = solve_finger_ik(finger, targets)
    assert result.reached.all(), result.residual.max()
    assert ((result.q >= lo - 1e-12) & (result.q <= hi + 1e-12)).all()
    err = np.linalg.norm(finger_positions(finger, result.q) - targets, axis=1)
    assert err.max() < 1e-4
    np.testing.assert_allclose(err, result.residual, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(FINGER_NAMES), st.floats(0, 1), st.floats(0, 1), st.floats(0, 1))
def test_ik_round_trip_property(hand, name, a, b, c) -> None:
    finger = hand.finger(name)
    lo, hi = finger_box(finger)
    q = lo + np.array([a, b, c]) * (hi - lo)
    target = finger_positions(finger, q[None])[0]
    result = solve_finger_ik(finger, target)
    assert result.reached[0]
    assert np.linalg.norm(finger_positions(finger, result.q[None])[0] - target) < 1e-4


def test_unreachable_targets_are_reported_with_their_residual(hand) -> None:
    middle = hand.finger("middle")
    far = np.array(middle.mount.xyz) + [0.2, 0.0, 0.0]  # 20 cm out: beyond the 66.5 mm finger
    behind = np.array(middle.mount.xyz) + [0.0, 0.0, 0.05]  # the back of the hand: flexion is 0..90
    result = solve_finger_ik(middle, np.stack([far, behind]))
    assert not result.reached.any()
    assert result.residual[0] > 0.2 - 0.0666
    assert result.residual[1] > 0.005
    lo, hi = finger_box(middle)
    assert ((result.q >= lo) & (result.q <= hi)).all()


def test_hand_ik_keeps_unrequested_fingers_and_strict_raises(hand, rng, random_joints) -> None:
    seed = random_joints(hand, rng, 1)[0]
    goal = random_joints(hand, rng, 1)[0]
    tips = fingertip_positions(hand, goal)
    result = solve_hand_ik(hand, {"index": tips[1], "thumb": tips[0]}, seed)
    assert result.success and set(result.residuals) == {"index", "thumb"}
    np.testing.assert_array_equal(result.q[6:], seed[6:])
    reached = fingertip_positions(hand, result.q)
    assert np.linalg.norm(reached[:2] - tips[:2], axis=1).max() < 1e-4
    with pytest.raises(UnreachableTargetError, match="little residual") as info:
        solve_hand_ik(hand, {"little": [1.0, 0.0, 0.0]}, strict=True)
    assert info.value.residuals["little"] > 0.8
    soft = solve_hand_ik(hand, {"little": [1.0, 0.0, 0.0]})
    assert not soft.success and not soft.reached["little"]


def test_bad_ik_input(hand) -> None:
    with pytest.raises(TargetError, match="pinky"):
        solve_hand_ik(hand, {"pinky": [0.1, 0, 0]})
    with pytest.raises(TargetError, match="nan"):
        solve_hand_ik(hand, {"index": [0.1, float("nan"), 0]})
    with pytest.raises(TargetError, match=r"\[0.1, 0.0\]"):
        solve_hand_ik(hand, {"index": [0.1, 0.0]})
    seed = np.zeros(15)
    seed[4] = 2.0
    with pytest.raises(JointLimitError, match="index_mcp_pitch"):
        solve_hand_ik(hand, {"index": [0.1, 0, 0]}, seed)
    with pytest.raises(ValueError, match="-1"):
        IKOptions(tolerance=-1.0)
    with pytest.raises(ValueError, match="max_iterations"):
        IKOptions(max_iterations=0)
