"""The lockstep gate, the rail player and the baselines' pure parts (no ROS)."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np
import pytest

from hiro_msgs_py import topics
from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim import closed_loop_baselines as bl
from hiro_sim.errors import SimError
from hiro_sim.lockstep import RESEND_S, EpisodeCounters, FrameGate, Lockstep, RailPlayer, format_status, parse_status
from hiro_sim.rail_profile import make_rail_profile


class Jobs:
    """A stand-in for hiro_sim.stepping.Inbox: ``due`` lists (wall delay, job) to post."""

    def __init__(self, due: list[tuple[float, Callable[[], None]]]) -> None:
        self.start = time.monotonic()
        self.due = deque(sorted(due, key=lambda d: d[0]))
        self.closed = False

    def run_pending(self) -> int:
        n = 0
        while self.due and time.monotonic() - self.start >= self.due[0][0]:
            self.due.popleft()[1]()
            n += 1
        return n

    def wait(self, timeout: float | None) -> None:
        time.sleep(min(timeout or 0.0, 0.01))


def test_the_gate_opens_on_the_awaited_stamp_only() -> None:
    gate = FrameGate(timeout_s=2.0)
    gate.reset(t0_ns=5)
    gate.frame(1000)
    applied: list[int] = []

    def answer(stamp: int) -> Callable[[], None]:
        return lambda: applied.append(stamp) if gate.accept(stamp) else None

    jobs = Jobs([(0.0, answer(999)), (0.05, answer(1000)), (0.06, answer(1000))])
    assert gate.wait(jobs) is True
    assert applied == [1000] and gate.awaited is None
    jobs.run_pending()  # the duplicate answer, after the gate opened: dropped
    time.sleep(0.02)
    jobs.run_pending()
    assert applied == [1000]
    assert gate.episode == EpisodeCounters(t0_ns=5, frames=1, missed=0, dropped=2)


def test_a_refused_answer_leaves_the_frame_waiting() -> None:
    """A malformed answer with the awaited stamp (its handler refuses it) opens nothing: the
    frame's own answer, after it, is still applied at the frame's instant."""
    gate = FrameGate(timeout_s=2.0)
    gate.frame(1000)
    assert gate.accept(1000, lambda: False) is False
    assert gate.awaited == 1000 and gate.episode.dropped == 0
    assert gate.accept(1000, lambda: True) is True and gate.awaited is None
    ls = Lockstep(timeout_s=2.0)
    ls.gate.frame(7)
    seen: list[str] = []
    ls.answer(lambda m: seen.append(m) or False, "malformed", 7)
    assert ls.gate.awaited == 7
    ls.answer(lambda m: seen.append(m) or None, "valid", 7)  # None: a handler that cannot refuse
    assert ls.gate.awaited is None and seen == ["malformed", "valid"]


def test_an_unanswered_frame_is_resent_then_missed() -> None:
    gate = FrameGate(timeout_s=1.2)
    gate.frame(7)
    resent: list[float] = []
    t0 = time.monotonic()
    assert gate.wait(Jobs([]), resend=lambda: resent.append(time.monotonic() - t0)) is False
    took = time.monotonic() - t0
    assert 1.2 <= took < 2.0
    assert len(resent) == 2 and resent[0] == pytest.approx(RESEND_S, abs=0.15)
    assert gate.episode.missed == 1 and gate.total_missed == 1 and gate.awaited is None
    # a late answer to the missed frame is dropped, not applied at a later instant
    assert gate.accept(7) is False and gate.episode.dropped == 1
    with pytest.raises(SimError, match="lockstep_timeout_s"):
        FrameGate(0.0)


def test_a_resent_frame_answered_late_keeps_its_instant() -> None:
    gate = FrameGate(timeout_s=3.0)
    gate.frame(42)
    resends: list[int] = []
    jobs = Jobs([(RESEND_S + 0.2, lambda: None if gate.accept(42) else resends.append(-1))])
    assert gate.wait(jobs, resend=lambda: resends.append(1)) is True
    assert resends == [1] and gate.episode.missed == 0


def test_the_rail_player_follows_the_profile_at_its_rate() -> None:
    profile = make_rail_profile("cup", 7)
    player = RailPlayer(profile, t0=100.0, rate_hz=50.0)
    assert player.first_target() == pytest.approx(profile.start_height)
    assert player.next_time == pytest.approx(100.02)
    assert player.due(100.01) is None
    now, targets = 100.0, []
    while player.next_time < np.inf:
        now = player.next_time
        target = player.due(now)
        assert target is not None
        targets.append((now - 100.0, target))
    times = np.array([t for t, _ in targets])
    assert np.allclose(np.diff(times), 0.02) and times[-1] >= profile.duration - 1e-9
    assert np.allclose([v for _, v in targets], profile.target(times))
    # a stop that came late (several periods) jumps to the current target
    late = RailPlayer(profile, t0=0.0)
    assert late.due(5.005) == pytest.approx(profile.target(5.0))


def test_the_status_line_round_trips() -> None:
    c = EpisodeCounters(t0_ns=123_000_000_000, frames=195, missed=1, dropped=2, steps=380)
    line = f"ok; {format_status(c, pending=17)}"
    assert parse_status(line) == EpisodeCounters(123_000_000_000, 195, 1, 2, 380, 17)
    assert parse_status("ok") is None


def test_the_replay_is_warped_phase_by_phase() -> None:
    a, b = make_rail_profile("cup", 1), make_rail_profile("cup", 2)
    assert a.times != b.times
    for i in range(len(a.times)):
        assert bl.warp(a.times[i], a, b) == pytest.approx(b.times[i])
    mid = 0.5 * (a.phase_start("dwell") + a.phase_end("dwell"))
    assert bl.warp(mid, a, b) == pytest.approx(0.5 * (b.phase_start("dwell") + b.phase_end("dwell")))
    assert bl.warp(a.duration + 1.0, a, b) == pytest.approx(b.duration + 1.0)


def test_the_recorded_episode_start_is_found_from_the_rail() -> None:
    profile = make_rail_profile("cup", 3)
    t = np.arange(0.0, profile.duration, 0.02)
    start = 4.321  # the recording began this long before the episode
    stamps = t + 1000.0 - start
    rail = np.asarray(profile.target(t - start))
    assert bl.episode_start_s(stamps, rail, profile) == pytest.approx(1000.0, abs=0.03)
    # the carriage first rises to the start height from where the last episode left it
    rising = np.where(t < 1.0, profile.start_height - 0.03 * (1.0 - t), rail)
    assert bl.episode_start_s(stamps, rising, profile) == pytest.approx(1000.0, abs=0.03)
    from hiro_bc.errors import EpisodeError

    with pytest.raises(EpisodeError, match="never descends"):
        bl.episode_start_s(stamps, np.full_like(stamps, profile.start_height), profile)


def test_baseline_commands() -> None:
    rail = make_rail_profile("cup", 11)
    never = bl.make_baseline("never_step", "cup", 11, rail, None)
    topic, steps = never.command(3.0)  # type: ignore[misc]
    assert never.mode == bl.POSITION and topic == topics.JOINT_STEP and not steps.any()
    wearer = bl.make_baseline("wearer", "cup", 11, rail, None)
    topic, q_open = wearer.command(0.0)  # type: ignore[misc]
    _, q_closed = wearer.command(rail.phase_end("dwell"))  # type: ignore[misc]
    assert wearer.mode == bl.TEACH and topic == topics.WEARER_TARGETS and q_open.shape == (NUM_JOINTS,)
    assert np.abs(q_closed - q_open).max() > 0.3  # the wearer's plan closes the hand
    from hiro_bc.errors import EpisodeError

    with pytest.raises(EpisodeError, match="demonstrations"):
        bl.make_baseline("replay", "cup", 11, rail, None)
    assert bl.placement_distance(bl.placement("cup", 5), bl.placement("cup", 5)) == 0.0
    assert bl.placement_distance(bl.placement("cup", 5), bl.placement("cup", 6)) > 0.0
