"""The virtual wearer and the rail profile (pure) plus an in-process TEACH episode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import JOINT_INDEX
from hiro_msgs_py.tasks import APPROACH_HEIGHT_M, BC_TASKS
from hiro_sim.errors import SimConfigError, TaskError
from hiro_sim.rail_profile import PHASES, RailTiming, make_rail_profile
from hiro_sim.rig_setup import RAIL_MAX_SPEED_MPS, RAIL_TRAVEL_M
from hiro_sim.success import RotationDetector
from hiro_sim.tasks import TASKS, Sweep, task_spec
from hiro_sim.tasks.foam_rotate import CLOSE_START_HEIGHT_M
from hiro_sim.wearer import ObjectOffset, VirtualWearer, episode_plan, offset_from_world, yaw_of

ALL_TASKS = tuple(TASKS)


def test_every_task_has_timing_and_the_bc_tasks_come_first() -> None:
    assert all(isinstance(spec.timing, RailTiming) for spec in TASKS.values())
    assert ALL_TASKS[: len(BC_TASKS)] == BC_TASKS


@pytest.mark.parametrize("task", ALL_TASKS)
@pytest.mark.parametrize("seed", [None, 0, 7, 123456])
def test_rail_profile_shape(task: str, seed: int | None) -> None:
    p = make_rail_profile(task, seed)
    spec = task_spec(task)
    assert len(p.times) == len(PHASES) + 1 and p.times[0] == 0.0
    assert np.all(np.diff(p.times) >= 0)
    assert p.start_height == pytest.approx(spec.obj.height + spec.start_height)
    # the in-hand rotations start close to their object, every other task at the approach height
    close = spec.detector is RotationDetector
    assert p.start_height - spec.obj.height == pytest.approx(CLOSE_START_HEIGHT_M if close else APPROACH_HEIGHT_M)
    assert 0.0 <= p.grasp_height <= p.start_height <= RAIL_TRAVEL_M
    assert p.top_height >= p.grasp_height
    # sampled targets move no faster than the carriage can
    t, z = p.sample(200.0)
    assert np.all(np.abs(np.diff(z) / np.diff(t)) <= RAIL_MAX_SPEED_MPS + 1e-9)
    assert p.target(0.0) == p.start_height and p.target(p.duration + 5) == p.top_height
    assert p.phase(p.phase_start("dwell") + 1e-6) == "dwell"


def test_rail_profile_is_deterministic_and_varies_with_the_seed() -> None:
    a, b = make_rail_profile("cup", 5), make_rail_profile("cup", 5)
    assert a == b
    others = {make_rail_profile("cup", s).times for s in range(6)}
    assert len(others) == 6
    nominal = make_rail_profile("cup", None)
    assert nominal.grasp_height == pytest.approx(TASKS["cup"].timing.grasp_gap_m)


def test_rail_timing_rejects_bad_values() -> None:
    with pytest.raises(TaskError, match="descend_speed"):
        RailTiming(descend_speed=1.0)
    with pytest.raises(TaskError, match="dwell_s"):
        RailTiming(dwell_s=-1.0)
    with pytest.raises(TaskError, match="unknown task"):
        make_rail_profile("juggling", 1)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_wearer_script_within_joint_limits_and_deterministic(task: str) -> None:
    hand = load_hand_model()
    lo, hi = hand.lower_limits, hand.upper_limits
    for seed in (0, 3):
        t, q, rail = VirtualWearer(task, seed).script(25.0)
        t2, q2, rail2 = VirtualWearer(task, seed).script(25.0)
        np.testing.assert_array_equal(q, q2)
        np.testing.assert_array_equal(rail, rail2)
        assert q.shape == (t.shape[0], 15) and np.all(np.isfinite(q))
        assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
        # open during the approach, closed (somewhere) during the dwell
        w = VirtualWearer(task, seed)
        approach = q[t < w.close_start]
        dwell_end = w.rail.phase_end("dwell")
        closed = q[(t > w.close_start + w.close_s + 0.2) & (t < dwell_end)]
        assert np.abs(approach - w.open).max() < 1e-9
        assert np.abs(closed - w.open).max() > math.radians(30)
    a = VirtualWearer(task, 0).script(25.0)[1]
    b = VirtualWearer(task, 1).script(25.0)[1]
    assert not np.array_equal(a, b), "the seed must vary the demonstration"


@pytest.mark.parametrize("task", sorted(n for n, spec in TASKS.items() if spec.sweep))
def test_manipulation_tasks_move_during_the_dwell(task: str) -> None:
    w = VirtualWearer(task, 2)
    t, q, _ = w.script(50.0)
    start = w.close_start + w.close_s + w.config.finger_lag_s
    window = q[(t > start) & (t < w.rail.phase_end("dwell"))]
    assert np.ptp(window, axis=0).max() > math.radians(10)
    assert w.phase(start + 0.5) in ("rotating", "unscrewing")


def test_the_faucet_stroke_goes_through_its_keyframes_and_only_moves_its_finger() -> None:
    w = VirtualWearer("faucet", None)
    sweep = TASKS["faucet"].sweep
    assert sweep is not None
    t, q, _ = w.script(200.0)
    start = w.close_start + w.close_s + w.config.finger_lag_s
    window = q[(t > start) & (t < w.rail.phase_end("dwell"))]
    j = JOINT_INDEX["little_mcp_roll"]
    for roll, pitch, pip in sweep.keyframes:  # every keyframe is reached (within 1 deg)
        err = np.abs(np.degrees(window[:, j : j + 3]) - (roll, pitch, pip)).max(axis=1)
        assert err.min() < 1.0
    others = np.delete(window, [j, j + 1, j + 2], axis=1)
    assert np.ptp(others, axis=0).max() == 0.0
    # The stroke ends where it began (the open little finger): a ratchet, not a drift.
    assert np.degrees(np.abs(q[t > w.rail.phase_end("dwell")][:, j : j + 3])).max() < 1e-6


@pytest.mark.parametrize(
    "bad",
    [
        dict(fingers=()),
        dict(keyframes=()),
        dict(cycles=0),
        dict(fingers=("pinky",)),
        dict(keyframes=((0.0, 1.0),)),
        dict(keyframes=((0.0, math.nan, 0.0),)),
        dict(phase=""),
    ],
)
def test_bad_sweeps_are_rejected(bad) -> None:
    args = dict(fingers=("little",), keyframes=((0.0, 90.0, 0.0),), phase="rotating", cycles=2) | bad
    with pytest.raises(SimConfigError):
        Sweep(**args)


def test_contact_freezes_a_blocked_joint_at_a_bounded_squeeze() -> None:
    w = VirtualWearer("tennis_ball", 4)  # a task that closes on contact
    t = w.close_start + w.close_s + 0.5
    plan = w.planned_targets(t)
    blocked = w.open.copy()  # the object stopped every finger at the pre-shape
    cmd = w.command(t, blocked)
    flexion = np.arange(15) % 3 != 0
    lagging = flexion & (plan - blocked > w.config.contact_lag_rad)
    assert lagging.any()
    assert np.all(cmd.contact[lagging])
    np.testing.assert_allclose(cmd.joint_targets[lagging], blocked[lagging] + w.config.squeeze_rad)
    # the freeze is remembered (no re-closing later) until reset
    later = w.command(t + 1.0, blocked)
    np.testing.assert_allclose(later.joint_targets[lagging], cmd.joint_targets[lagging])
    w.reset()
    free = w.command(t, plan)
    assert not free.contact.any()
    np.testing.assert_allclose(free.joint_targets, plan)


def test_late_or_stale_readings_are_not_felt_as_contact() -> None:
    w = VirtualWearer("tennis_ball", 4)  # a task that closes on contact
    t = w.close_start + 0.6 * w.close_s
    # Commands every 10 ms up to t; the hand follows the plan 80 ms late (a slow node), still
    # moving at the planned speed: no contact although it trails the targets.
    for k in range(60, 0, -1):
        tk = t - 0.01 * k
        cmd = w.command(tk, w.planned_targets(tk - 0.08), measured_t=tk - 0.005)
    assert not cmd.contact.any()
    # A reading 0.5 s old is not used at all, even if it shows the fingers at the pre-shape.
    stale = w.command(t, w.open, measured_t=t - 0.5)
    assert not stale.contact.any()
    # The same, fresh and stopped, is contact.
    w.command(t + 0.01, w.open, measured_t=t + 0.005)
    felt = w.command(t + 0.02, w.open, measured_t=t + 0.015)
    assert felt.contact.any()


def test_the_cup_hook_closes_to_the_limits_whatever_is_felt_and_the_thumb_feels() -> None:
    """The fingers of a hook close to their limits whatever they feel; the opposing thumb,
    held back at the open pose, is felt blocked and only squeezes beyond where it stopped."""
    w = VirtualWearer("cup", 4)
    t = w.close_start + w.close_s + 0.5
    for k in range(3):
        cmd = w.command(t + 0.01 * k, w.open)
    fingers = np.arange(15) >= JOINT_INDEX["index_mcp_roll"]
    assert not cmd.contact[fingers].any()
    assert cmd.contact[JOINT_INDEX["thumb_mcp_pitch"]] and cmd.contact[JOINT_INDEX["thumb_pip"]]
    np.testing.assert_allclose(cmd.joint_targets[fingers], w.planned_targets(t + 0.02)[fingers])
    thumb = [JOINT_INDEX["thumb_mcp_pitch"], JOINT_INDEX["thumb_pip"]]
    np.testing.assert_allclose(cmd.joint_targets[thumb], w.open[thumb] + w.config.squeeze_rad)
    pip = [JOINT_INDEX[f"{f}_pip"] for f in ("index", "middle", "ring", "little")]
    assert np.degrees(cmd.joint_targets[pip]).min() > 85.0


def test_object_offset_leans_the_rolls_and_is_clipped() -> None:
    base = VirtualWearer("cup", 1)
    lean = VirtualWearer("cup", 1, ObjectOffset(lateral=0.01))
    roll = np.arange(15) % 3 == 0
    assert np.all(lean.close[roll] - base.close[roll] > 0)
    huge = VirtualWearer("cup", 1, ObjectOffset(lateral=10.0))
    hand = load_hand_model()
    assert np.all(huge.close <= hand.upper_limits)
    with pytest.raises(SimConfigError):
        ObjectOffset(lateral=math.nan)


def test_offset_from_world_and_yaw() -> None:
    rot = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # palm +y = world +z
    off = offset_from_world("cup", [0.012, 0.0, 0.005], 0.2, [0.01, 0.0, 0.0], rot)
    assert off.reach == pytest.approx(0.002) and off.lateral == pytest.approx(0.005)
    assert yaw_of((math.cos(0.3), 0, 0, math.sin(0.3))) == pytest.approx(0.6)


def test_episode_plan() -> None:
    plan = episode_plan(["cup", "faucet"], 2, 3)
    assert [(e.task, e.index, e.count) for e in plan] == [
        ("cup", 1, 2),
        ("cup", 2, 2),
        ("faucet", 1, 2),
        ("faucet", 2, 2),
    ]
    assert len({e.seed for e in plan}) == 4 and all(e.seed > 0 for e in plan)
    assert plan == episode_plan(["cup", "faucet"], 2, 3)
    with pytest.raises(TaskError):
        episode_plan(["nope"], 1, 0)
    with pytest.raises(SimConfigError):
        episode_plan(["cup"], 0, 0)
