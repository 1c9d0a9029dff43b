"""Eq. 5 (end-effector vector): where it agrees with the D-H table and where it does not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.end_effector import end_effector_vector, end_effector_vector_eq5


@pytest.fixture
def middle(hand):
    return hand.finger("middle")


def test_x_agrees_and_corrected_z_is_the_mirrored_dh_z(middle, rng) -> None:
    q = np.column_stack([np.zeros(300), rng.uniform(0, math.pi / 2, (300, 2))])  # roll = 0
    ours = end_effector_vector(middle, q)
    dip = coupling_angle(middle.coupling, q[:, 2])
    printed = end_effector_vector_eq5(q[:, 1], q[:, 2], dip, dip)
    corrected = end_effector_vector_eq5(q[:, 1], q[:, 2], dip, dip, corrected=True)
    np.testing.assert_allclose(printed[:, 0] * 1e-3, ours[:, 0], atol=1e-14)
    np.testing.assert_allclose(ours[:, 1], 0.0, atol=1e-15)  # planar at zero roll, like Eq. 5
    np.testing.assert_allclose(corrected[:, 2] * 1e-3, -ours[:, 2], atol=1e-14)
    np.testing.assert_allclose(ours[:, 4], q[:, 1] + q[:, 2] + dip, atol=1e-15)


def test_printed_z_disagrees_with_the_dh_table(middle) -> None:
    pitch, pip = math.radians(30), math.radians(20)
    dip = float(coupling_angle(middle.coupling, pip))
    ours = end_effector_vector(middle, [0.0, pitch, pip])
    printed = end_effector_vector_eq5(pitch, pip, dip, dip)
    # sigma4 has 17.5 sin(t2 - t1) where the D-H product has 17.5 sin(t1 + t2), so the mirrored
    # printed z misses the D-H z by 17.5 (sin(-10 deg) + sin(50 deg)) mm = 10.4 mm here
    gap = printed[2] * 1e-3 + ours[2]
    assert gap == pytest.approx(0.0175 * (math.sin(math.radians(-10)) + math.sin(math.radians(50))), abs=1e-12)
    assert gap > 0.01
    # its "orientation" exp(t4 / pi) is 1 at the open pose, where the D-H flexion is 0
    assert end_effector_vector_eq5(0, 0, 0, 0)[4] == 1.0
    assert end_effector_vector(middle, [0.0, 0.0, 0.0])[4] == 0.0


def test_roll_moves_out_of_the_eq5_plane(middle) -> None:
    ours = end_effector_vector(middle, [0.3, 0.4, 0.5])
    assert abs(ours[1]) > 0.01
    assert ours[5] == 0.3
