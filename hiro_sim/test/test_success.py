"""Success detectors (pure)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hiro_sim.rail_profile import make_rail_profile
from hiro_sim.success import JointAngleDetector, LiftDetector, ObjectObservation, RotationDetector, observation_rows
from hiro_sim.tasks import task_spec


def obs(t: float, z: float = 0.0, yaw: float = 0.0, hinge: float = 0.0, x: float = 0.0):
    return ObjectObservation(t, np.array([x, 0.0, z]), np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]), hinge)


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
    dropped = d.update(obs(6.0, z=0.40))
    assert dropped.success  # latches
    assert "held 0.00 s, longest 2.00 (need 2.0)" in dropped.detail  # and says why


def test_rotation_detector_rejects_a_thrown_object() -> None:
    d = RotationDetector(angle_rad=math.radians(30), max_shift_m=0.1, hold_s=0.0)
    d.reset(obs(0.0))
    assert not d.update(obs(1.0, yaw=math.radians(20))).success
    assert not d.update(obs(1.0, yaw=math.radians(40), x=0.2)).success
    assert d.update(obs(2.0, yaw=math.radians(40))).success


def test_rotation_must_be_kept_not_a_swing_that_springs_back() -> None:
    d = RotationDetector(angle_rad=math.radians(30), hold_s=1.0)
    d.reset(obs(0.0))
    # A finger swings the block past 30 deg and it springs back when the finger lets go.
    assert not d.update(obs(1.0, yaw=math.radians(40))).success
    assert not d.update(obs(1.5, yaw=math.radians(40))).success
    assert not d.update(obs(1.6, yaw=math.radians(5))).success
    assert not d.update(obs(2.0, yaw=math.radians(45))).success  # the hold restarts
    assert not d.update(obs(2.9, yaw=math.radians(45))).success
    status = d.update(obs(3.0, yaw=math.radians(45)))
    assert status.success and "max 45.0" in status.detail
    assert d.update(obs(4.0, yaw=0.0)).success  # latches


def test_faucet_detector_counts_the_unscrewing_direction_only() -> None:
    d = JointAngleDetector(angle_rad=math.radians(45))
    d.reset(obs(0.0, hinge=0.3))
    assert not d.update(obs(1.0, hinge=0.3 - math.radians(90))).success
    assert d.update(obs(2.0, hinge=0.3 + math.radians(46))).success


def test_faucet_detector_ignores_what_the_descent_turns() -> None:
    d = JointAngleDetector(angle_rad=math.radians(45), baseline_after_s=4.0)
    d.reset(obs(10.0, hinge=0.0))
    # The hand coming down nudges the handle by 50 deg: not counted.
    status = d.update(obs(12.0, hinge=math.radians(50)))
    assert not status.success and "not counted" in status.detail
    assert not d.update(obs(14.0, hinge=math.radians(50))).success  # baseline taken here
    assert not d.update(obs(15.0, hinge=math.radians(90))).success  # 40 deg by the hand
    status = d.update(obs(16.0, hinge=math.radians(96)))
    assert status.success and "46.0 deg by the hand" in status.detail


def test_the_faucet_task_waits_for_the_slowest_descent() -> None:
    spec = task_spec("faucet")
    detector = spec.detector()
    assert isinstance(detector, JointAngleDetector)
    slowest = max(make_rail_profile("faucet", seed).phase_start("dwell") for seed in range(1, 200))
    assert slowest <= detector.baseline_after_s <= slowest + 2.0


def test_rotation_angle_is_the_angle_between_orientations() -> None:
    """q and -q are the same orientation; a yaw of 1 rad is 57.3 deg."""
    d = RotationDetector()
    d.reset(obs(0.0))
    flipped = obs(0.5)
    assert "rotated 0.0 deg" in d.update(ObjectObservation(0.5, flipped.position, -flipped.quat)).detail
    assert "rotated 57.3 deg" in d.update(obs(1.0, yaw=1.0)).detail


@pytest.mark.parametrize("bad", [dict(lift_m=0.0), dict(hold_s=-1.0)])
def test_invalid_thresholds_are_rejected(bad) -> None:
    with pytest.raises(ValueError, match="lift_m"):
        LiftDetector(**bad)


@pytest.mark.parametrize(
    "make",
    [
        lambda: RotationDetector(hold_s=-1.0),
        lambda: JointAngleDetector(baseline_after_s=-0.5),
        lambda: JointAngleDetector(angle_rad=0.0),
    ],
)
def test_invalid_rotation_and_hinge_thresholds_are_rejected(make) -> None:
    with pytest.raises(ValueError, match="must be"):
        make()


EVERY_DETECTOR = [
    lambda: LiftDetector(lift_m=0.02, hold_s=0.3),
    lambda: RotationDetector(hold_s=0.3),
    lambda: JointAngleDetector(angle_rad=math.radians(20), baseline_after_s=0.2),
]
"""One detector of each kind, fresh per call (the batched-path tests compare two)."""


@pytest.mark.parametrize("make", EVERY_DETECTOR)
def test_advance_then_status_equals_update_at_every_point(make) -> None:
    """The batched path (advance per observation, one status at the end) says exactly what
    update() said after the same observations, wherever the batch ends."""
    rng = np.random.default_rng(5)
    start = ObjectObservation(0.0, np.array([0.0, 0.0, 0.5]), np.array([1.0, 0, 0, 0]), 0.0)
    by_update, by_advance = make(), make()
    by_update.reset(start)
    by_advance.reset(start)
    z, angle, hinge = 0.5, 0.0, 0.0
    for i in range(1, 400):
        z += rng.normal(0, 0.004)
        angle += rng.normal(0, 0.03)
        hinge += rng.normal(0.002, 0.01)
        quat = np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])
        obs = ObjectObservation(i * 0.01, np.array([0.01 * math.sin(i), 0.0, z]), quat, hinge)
        expected = by_update.update(obs)
        by_advance.advance(obs)
        if i % 7 == 0 or i == 399:  # a "batch" ends here
            assert by_advance.status() == expected


@pytest.mark.parametrize("make", EVERY_DETECTOR)
def test_a_block_of_rows_gives_exactly_what_one_observation_at_a_time_gives(make) -> None:
    """``advance_rows`` on blocks of varying length (how the simulator's batches feed it) ends
    in the same state, field by field with ``==``, as ``advance`` one observation at a time."""
    rng = np.random.default_rng(9)
    start = ObjectObservation(0.0, np.array([0.0, 0.0, 0.5]), np.array([1.0, 0, 0, 0]), 0.0)
    single, blocked = make(), make()
    single.reset(start)
    blocked.reset(start)
    observations = []
    z, angle, hinge = 0.5, 0.0, 0.0
    for i in range(1, 600):
        z += rng.normal(0, 0.004)
        angle += rng.normal(0, 0.03)
        hinge += rng.normal(0.002, 0.01)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        quat = np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])
        observations.append(
            ObjectObservation(i * 0.01, np.array([0.01 * math.sin(i), rng.normal(0, 0.01), z]), quat, hinge)
        )
    k = 0
    while k < len(observations):
        n = int(rng.integers(1, 40))
        block = observations[k : k + n]
        for o in block:
            single.advance(o)
        blocked.advance_rows(observation_rows(*block))
        k += n
        assert vars(single).keys() == vars(blocked).keys()
        for name, value in vars(single).items():
            assert np.array_equal(value, vars(blocked)[name]), name
        assert single.status() == blocked.status()
