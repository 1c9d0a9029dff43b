"""Success detectors (pure)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hiro_sim.success import (
    JointAngleDetector,
    LiftDetector,
    ObjectObservation,
    RotationDetector,
    quat_angle,
)


def obs(t: float, z: float = 0.0, yaw: float = 0.0, hinge: float = 0.0, x: float = 0.0):
    return ObjectObservation(t, np.array([x, 0.0, z]),
                             np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]), hinge)


def test_lift_needs_height_and_uninterrupted_hold() -> None:
    d = LiftDetector(lift_m=0.02, hold_s=2.0)
    d.reset(obs(0.0, z=0.4))
    assert not d.update(obs(0.5, z=0.41)).success  # 10 mm: not lifted
    assert not d.update(obs(1.0, z=0.43)).success  # lifted, held 0 s
    assert not d.update(obs(2.5, z=0.43)).success  # held 1.5 s
    assert not d.update(obs(2.6, z=0.40)).success  # dropped: the hold restarts
    d.update(obs(3.0, z=0.43))
    assert not d.update(obs(4.9, z=0.43)).success
    status = d.update(obs(5.0, z=0.43))
    assert status.success and "held 2.00 s" in status.detail
    assert d.update(obs(6.0, z=0.40)).success  # latches


def test_rotation_detector_rejects_a_thrown_object() -> None:
    d = RotationDetector(angle_rad=math.radians(30), max_shift_m=0.1)
    d.reset(obs(0.0))
    assert not d.update(obs(1.0, yaw=math.radians(20))).success
    assert not d.update(obs(1.0, yaw=math.radians(40), x=0.2)).success
    assert d.update(obs(2.0, yaw=math.radians(40))).success


def test_faucet_detector_counts_the_unscrewing_direction_only() -> None:
    d = JointAngleDetector(angle_rad=math.radians(45))
    d.reset(obs(0.0, hinge=0.3))
    assert not d.update(obs(1.0, hinge=0.3 - math.radians(90))).success
    assert d.update(obs(2.0, hinge=0.3 + math.radians(46))).success


def test_quat_angle() -> None:
    q0 = np.array([1.0, 0, 0, 0])
    assert quat_angle(q0, -q0) == pytest.approx(0.0)
    assert quat_angle(q0, obs(0, yaw=1.0).quat) == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [dict(lift_m=0.0), dict(hold_s=-1.0)])
def test_invalid_thresholds_are_rejected(bad) -> None:
    with pytest.raises(ValueError, match="lift_m"):
        LiftDetector(**bad)
