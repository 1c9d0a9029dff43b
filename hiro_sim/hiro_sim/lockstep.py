"""Lockstep evaluation: the simulator waits at every camera frame for that frame's answer (pure).

In ``time_mode: lockstep`` the ``sim`` node advances only the control ticks that ``sim/step``
asked for (as in ``stepped``), and at every camera frame it publishes the frame and then does
not step on until an *answer* stamped with that frame's stamp has arrived: a ``joint_step``
(the ``hiro_bc policy`` node stamps its JointStep with the image's stamp), a ``joint_command``
or a ``wearer/joint_targets`` (the evaluation's baselines).  The answer is applied at the
frame's simulated time; if none comes within ``lockstep_timeout_s`` of wall time the frame
is *missed* (counted, reported in ``task_status``) and the simulation goes on.  In lockstep
only answers to the awaited frame are applied; any other stamp (a late answer to a missed
frame, a repeated one) is dropped and counted, so the moment a command takes effect never
depends on how fast a process ran.

The rail follows the episode's ``hiro_sim.rail_profile`` (the wearer's and the evaluation's
single source of the rail motion), played by the simulator itself from the ``select_task``
instant at ``RAIL_RATE_HZ`` simulated: a rail command streamed by another process would land
at a simulated time that depends on the load.

The sensor noise restarts from the episode's seed at ``select_task``.  So a lockstep episode
is a function of the task, the seed and the policy's answers (and, through the rounding of
the simulated clock, which never runs backwards, of when it started): the same checkpoint and
seeds give the same outcome and step count whatever the load, unless a frame is missed
(reported).  ``GetTaskStatus.message`` carries the episode's counters
(``format_status`` / ``parse_status``).
"""

from __future__ import annotations

import contextlib
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hiro_msgs_py.conversions import joint_step_to_array
from hiro_msgs_py.errors import JointNameError, JointValueError
from hiro_sim.errors import SimError
from hiro_sim.rail_profile import RailProfile, make_rail_profile

RAIL_RATE_HZ = 50.0
"""Rail targets per simulated second in lockstep (the rate ``closed_loop`` streams them at in
realtime, ``command_rate_hz``)."""

GATE_POLL_S = 0.1
"""How often a waiting gate checks for shutdown, s (it wakes at once when a job arrives)."""

RESEND_S = 0.5
"""A frame still unanswered after this many wall seconds is published again (same image,
same stamp): a frame lost on its way (a best-effort subscriber, one not yet matched) is
answered late but at the same simulated instant.  A duplicate answer is dropped."""


class JobQueue(Protocol):
    """What the gate needs of ``hiro_sim.stepping.Inbox``."""

    @property
    def closed(self) -> bool: ...

    def run_pending(self) -> int: ...

    def wait(self, timeout: float | None) -> None: ...


@dataclass
class EpisodeCounters:
    """One lockstep episode's counters (since ``select_task``); ``pending``: the control
    ticks still to run (``parse_status`` only)."""

    t0_ns: int = 0
    frames: int = 0
    missed: int = 0
    dropped: int = 0
    steps: int = 0
    pending: int = 0


class FrameGate:
    """The wait at every camera frame (used by the stepping thread only)."""

    def __init__(self, timeout_s: float) -> None:
        if not timeout_s > 0:
            raise SimError(f"lockstep_timeout_s must be > 0, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.awaited: int | None = None
        self.episode = EpisodeCounters()
        self.total_frames = self.total_missed = self.resent = 0

    def reset(self, t0_ns: int) -> None:
        """A new episode starts at ``t0_ns`` (simulated): counters to zero, nothing awaited."""
        self.awaited = None
        self.episode = EpisodeCounters(t0_ns=t0_ns)

    def frame(self, stamp_ns: int) -> None:
        """A frame stamped ``stamp_ns`` was published: its answer is awaited."""
        self.awaited = stamp_ns
        self.episode.frames += 1
        self.total_frames += 1

    def accept(self, stamp_ns: int, apply: Callable[[], bool] | None = None) -> bool:
        """An answer stamped ``stamp_ns`` arrived: True (the gate opens) when it answers the
        awaited frame and ``apply()`` (when given) took it, else False: another stamp is
        dropped (counted); one that ``apply`` refused as malformed (its handler counted it)
        leaves the frame waiting for its answer."""
        if self.awaited is not None and stamp_ns == self.awaited:
            if apply is not None and not apply():
                return False
            self.awaited = None
            return True
        self.episode.dropped += 1
        return False

    def wait(self, jobs: JobQueue, resend: Callable[[], None] | None = None) -> bool:
        """Run ``jobs`` until the awaited frame is answered (True) or ``timeout_s`` passes
        (False: a missed frame) or ``jobs`` closes (False); ``resend()`` publishes the frame
        again every ``RESEND_S``."""
        start = time.monotonic()
        deadline, next_resend = start + self.timeout_s, start + RESEND_S
        while self.awaited is not None:
            if resend is not None and time.monotonic() >= next_resend:
                next_resend += RESEND_S
                self.resent += 1
                resend()
            if jobs.closed:
                return False
            jobs.run_pending()
            if self.awaited is None:
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.awaited = None
                self.episode.missed += 1
                self.total_missed += 1
                return False
            jobs.wait(min(remaining, GATE_POLL_S, max(next_resend - time.monotonic(), 0.0)))
        return True


class RailPlayer:
    """A rail profile played on simulated time from ``t0`` (s), one target per 1/``rate_hz``."""

    def __init__(self, profile: RailProfile, t0: float, rate_hz: float = RAIL_RATE_HZ) -> None:
        self.profile, self.t0, self.period = profile, float(t0), 1.0 / rate_hz
        self._i = 0

    @property
    def next_time(self) -> float:
        """Simulated time of the next target, s (inf once the profile is over)."""
        return self.t0 + (self._i + 1) * self.period if self._i * self.period < self.profile.duration else math.inf

    def first_target(self) -> float:
        return float(self.profile.target(0.0))

    def due(self, now: float) -> float | None:
        """The target to apply at ``now`` when the next one is due (else None)."""
        if now + 1e-9 < self.next_time:
            return None
        self._i = max(self._i + 1, int(math.floor((now + 1e-9 - self.t0) / self.period)))
        return float(self.profile.target(self._i * self.period))


class RailTarget(Protocol):
    """What the lockstep side commands of ``hiro_sim.simulation.Simulation``."""

    def set_rail_target(self, position: float) -> None: ...


class Runner(Protocol):
    """What the lockstep side needs of ``hiro_sim.sim_runner.HandSimRunner``."""

    @property
    def sim(self) -> RailTarget: ...

    def reseed_noise(self, seed: int) -> None: ...


class Lockstep:
    """The ``sim`` node's lockstep state (stepping thread only): the gate and the rail."""

    def __init__(self, timeout_s: float) -> None:
        self.gate = FrameGate(timeout_s)
        self.rail: RailPlayer | None = None

    def start_episode(self, runner: Runner, task: str, seed: int, now: float) -> None:
        """``select_task`` reset the scene at ``now`` (simulated s): new counters, the sensor
        noise from ``seed``, and the rail profile of (``task``, ``seed``) from now."""
        self.gate.reset(int(round(now * 1e9)))
        runner.reseed_noise(seed)
        self.rail = RailPlayer(make_rail_profile(task, seed), now)
        runner.sim.set_rail_target(self.rail.first_target())

    def await_answer(
        self, stamp_ns: int, jobs: JobQueue, resend: Callable[[], None], now: float, warn: Callable[[str], Any]
    ) -> None:
        """A frame stamped ``stamp_ns`` was published at ``now`` (simulated s): run ``jobs``
        until it is answered; a missed frame is reported through ``warn`` (at most one line
        per ``timeout_s`` of wall time)."""
        gate = self.gate
        gate.frame(stamp_ns)
        if not gate.wait(jobs, resend) and not jobs.closed:
            warn(
                f"lockstep: frame {gate.episode.frames} of the episode (t = {now:.3f} s simulated) missed: "
                f"no answer within {gate.timeout_s:g} s; the episode goes on"
            )

    def answer(self, handler: Callable[[Any], bool | None], msg: Any, stamp_ns: int) -> None:
        """Apply the stamped command ``msg`` through ``handler`` if it answers the awaited
        frame (a JointStep's steps are counted), else drop it.  ``handler`` returns False
        when ``msg`` is malformed (it counted why): the frame then still awaits its answer."""
        if not self.gate.accept(stamp_ns, lambda: handler(msg) is not False):
            return
        if hasattr(msg, "step"):  # a JointStep
            with contextlib.suppress(JointNameError, JointValueError):
                self.gate.episode.steps += int(np.count_nonzero(joint_step_to_array(msg)))

    def diagnostics(self) -> dict[str, int]:
        g = self.gate
        return {"lockstep_frames": g.total_frames, "lockstep_missed": g.total_missed, "lockstep_resent": g.resent}


_STATUS = re.compile(
    r"lockstep t0_ns=(?P<t0_ns>\d+) frames=(?P<frames>\d+) missed=(?P<missed>\d+) "
    r"dropped=(?P<dropped>\d+) steps=(?P<steps>\d+) pending=(?P<pending>\d+)"
)


def format_status(c: EpisodeCounters, pending: int) -> str:
    """The counters and the control ticks still ``pending`` (of ``sim/step``) as
    ``GetTaskStatus.message`` carries them (``parse_status`` reads it)."""
    return (
        f"lockstep t0_ns={c.t0_ns} frames={c.frames} missed={c.missed} "
        f"dropped={c.dropped} steps={c.steps} pending={pending}"
    )


def parse_status(message: str) -> EpisodeCounters | None:
    """``format_status``'s counters from a ``task_status`` message; None when the simulator
    does not run in lockstep."""
    m = _STATUS.search(message)
    return EpisodeCounters(**{k: int(v) for k, v in m.groupdict().items()}) if m else None
