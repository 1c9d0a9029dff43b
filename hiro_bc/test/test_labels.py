"""Labels of synthetic trajectories under both documented rules."""

from __future__ import annotations

import numpy as np
import pytest

from hiro_bc.labels import LabelRule, interpolate_positions, replay, step_labels
from hiro_msgs_py.joints import JOINT_STEP_RAD

STEP = JOINT_STEP_RAD
FRAME_NS = 66_666_667  # 15 Hz


def trajectory(rate_steps_per_frame: list[float], n_frames: int = 40, joint_hz: float = 200.0):
    """Joint j rises at rate_steps_per_frame[j] steps per frame (others still); 15 joints."""
    t = np.arange(int(n_frames * FRAME_NS * 1e-9 * joint_hz) + 2) / joint_hz
    q = np.zeros((t.size, 15))
    for j, r in enumerate(rate_steps_per_frame):
        q[:, j] = r * STEP * t / (FRAME_NS * 1e-9)
    frames = np.arange(n_frames, dtype=np.int64) * FRAME_NS + 5_000_000_000
    return frames, (t * 1e9).astype(np.int64) + 5_000_000_000, q


def test_tracking_fires_at_the_joints_speed() -> None:
    frames, jt, q = trajectory([0.5, 1.0, 2.0, 0.0])
    labels = step_labels(frames, jt, q, LabelRule("tracking", horizon_s=0.0))
    assert labels.shape == (40, 15) and labels.dtype == np.uint8
    # half a step per frame: a step every other frame; one per frame; saturated at one per frame
    assert abs(int(labels[:, 0].sum()) - 20) <= 1
    assert labels[1:, 1].all()
    assert labels[1:, 2].all()
    assert not labels[:, 3:].any()
    # replaying the steps stays within one step of the demonstration where it is reachable
    reached = replay(labels, q[0])
    demo = interpolate_positions(jt, q, frames)
    assert np.abs(reached[:, :2] - demo[:, :2]).max() <= STEP + 1e-9


def test_lookahead_misses_slow_motion_but_sees_fast() -> None:
    frames, jt, q = trajectory([0.5, 1.0, 2.0])
    labels = step_labels(frames, jt, q, LabelRule("lookahead", horizon_s=FRAME_NS * 1e-9))
    assert not labels[:, 0].any()  # half a step per horizon: never one full step ahead
    assert labels[:-1, 1].all() and labels[:-1, 2].all()


def test_opening_gives_no_steps_and_reclosing_steps_again() -> None:
    frames = np.arange(30, dtype=np.int64) * FRAME_NS
    jt = np.arange(0, 30 * FRAME_NS, 5_000_000, dtype=np.int64)
    k = jt / FRAME_NS  # frame units
    q = np.zeros((jt.size, 15))
    # close 10 steps (frames 0-10), open back to 0 (frames 10-20), close again (20-30)
    q[:, 0] = STEP * np.where(k < 10, k, np.where(k < 20, 20 - k, k - 20))
    labels = step_labels(frames, jt, q, LabelRule("tracking", horizon_s=0.0))[:, 0]
    assert labels[1:11].sum() >= 9
    assert not labels[11:20].any()
    assert labels[21:30].sum() >= 8


def test_horizon_anticipates() -> None:
    frames, jt, q = trajectory([0.0] * 15, n_frames=20)
    q[jt >= frames[10], 4] = 3 * STEP  # a jump at frame 10
    early = step_labels(frames, jt, q, LabelRule("tracking", horizon_s=2 * FRAME_NS * 1e-9))
    late = step_labels(frames, jt, q, LabelRule("tracking", horizon_s=0.0))
    assert early[:, 4].argmax() == 8 and late[:, 4].argmax() == 10
    assert early[:, 4].sum() == late[:, 4].sum() == 3


def test_rule_validation_and_round_trip() -> None:
    rule = LabelRule("lookahead", horizon_s=0.1)
    assert LabelRule.from_dict(rule.to_dict()) == rule
    with pytest.raises(ValueError, match="'sideways'"):
        LabelRule("sideways")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="horizon_s"):
        LabelRule(horizon_s=-1.0)
    with pytest.raises(ValueError, match=r"\(M, 15\)"):
        step_labels(np.zeros(2, np.int64), np.zeros(3, np.int64), np.zeros((3, 4)))


def test_ternary_labels_follow_flex_and_return_within_one_step() -> None:
    frames = np.arange(60, dtype=np.int64) * FRAME_NS
    jt = np.arange(0, 60 * FRAME_NS, 5_000_000, dtype=np.int64)
    k = jt / FRAME_NS
    q = np.zeros((jt.size, 15))
    # flex 15 steps (0.75 a frame), return to 0, hold: a stroke binary steps cannot imitate
    q[:, 0] = STEP * np.clip(np.where(k < 20, 0.75 * k, 15 - 0.75 * (k - 20)), 0, None)
    q[:, 1] = STEP * 0.3 * k  # slow rise
    rule = LabelRule("tracking", horizon_s=0.0, action="ternary")
    labels = step_labels(frames, jt, q, rule)
    assert labels.dtype == np.int8 and set(np.unique(labels)) <= {-1, 0, 1}
    assert (labels[:, 0] == -1).sum() >= 13 and (labels[:, 0] == 1).sum() >= 13
    assert not (labels[:, 1] < 0).any() and not labels[:, 2:].any()
    demo = interpolate_positions(jt, q, frames)
    assert np.abs(replay(labels, demo[0]) - demo).max() <= STEP + 1e-9
    binary = step_labels(frames, jt, q, LabelRule("tracking", horizon_s=0.0))
    assert np.abs(replay(binary, demo[0])[:, 0] - demo[:, 0]).max() > 10 * STEP  # never comes back
    # the rule round-trips; a dict from before the action mode is binary
    assert LabelRule.from_dict(rule.to_dict()) == rule
    old = {k: v for k, v in LabelRule().to_dict().items() if k != "action"}
    assert LabelRule.from_dict(old).action == "binary"
    with pytest.raises(ValueError, match="ternary labels follow the 'tracking' rule"):
        LabelRule("lookahead", action="ternary")
    with pytest.raises(ValueError, match="label action"):
        LabelRule(action="quaternary")  # type: ignore[arg-type]
