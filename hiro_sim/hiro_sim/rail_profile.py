"""The rail's motion in the paper's behaviour-cloning set-up, per task (pure).

The single source of truth for how the carriage moves during an episode: the virtual wearer
follows it when it records demonstrations, and the closed-loop policy evaluation replays it
(the policy only moves the fingers; the rail is scripted, as on the real rig).

Paper, Sec. V-B: "The HIRO Hand is positioned 100 mm above the object and lowered until the
object is in contact."  So an episode is, in rail coordinates (``rail`` joint of the scene,
metres; 0 = the open hand's lowest point on the table top, see ``scene_layout.SceneLayout``)::

    settle   hold the start height  (object height + hiro_msgs_py.tasks.APPROACH_HEIGHT_M,
             or + the task's own start height, e.g. 10 mm for foam_rotate)
    descend  down to the grasp height (the task's ``grasp_gap_m``: how high the open hand's
             lowest point stays above the table when it grips) at the descent speed
    dwell    hold while the fingers close (and, for foam_rotate / faucet, manipulate)
    lift     up by lift_m at the lift speed (0 for foam_rotate and faucet: nothing to lift)
    hold     hold the top so the success detector can see the object held (2 s needed)

Variation (seeded, documented, all uniform): every phase duration is scaled by
``1 + U(-timing, +timing)``, the descent and lift speeds by ``1 + U(-speed, +speed)``, and the
grasp height shifted by ``U(-depth_m, +depth_m)`` (never below 0).  The same (task, seed)
always gives the same profile; ``seed=None`` gives the nominal profile.  Speeds never exceed
the carriage's ``rig_setup.RAIL_MAX_SPEED_MPS``.  Each task's nominal timing is its
``TaskSpec.timing`` (``hiro_sim.tasks``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from hiro_sim.errors import TaskError
from hiro_sim.rig_setup import RAIL_MAX_SPEED_MPS, RAIL_TRAVEL_M
from hiro_sim.tasks import TaskSpec, task_spec
from hiro_sim.tasks.spec import POLICY_FULL_CURL_S, RailTiming

PHASES: Final[tuple[str, ...]] = ("settle", "descend", "dwell", "lift", "hold")
"""The phases of every profile, in order (a phase may last 0 s)."""


@dataclass(frozen=True)
class RailVariation:
    """Half-widths of the seeded variation: relative ``timing`` and ``speed``, ``depth_m``."""

    timing: float = 0.15
    speed: float = 0.15
    depth_m: float = 0.003

    def __post_init__(self) -> None:
        if not (0.0 <= self.timing < 1.0 and 0.0 <= self.speed < 1.0 and self.depth_m >= 0.0):
            raise TaskError(f"variation must have 0 <= timing, speed < 1 and depth_m >= 0, got {self}")


@dataclass(frozen=True)
class RailProfile:
    """A piecewise-linear rail target vs time.

    ``times``: ``(6,)`` knot times, s since the episode start (non-decreasing, first 0);
    ``heights``: ``(6,)`` rail targets at the knots, m.  Phase ``PHASES[i]`` runs from
    ``times[i]`` to ``times[i + 1]``.
    """

    task: str
    seed: int | None
    times: tuple[float, ...]
    heights: tuple[float, ...]

    @property
    def start_height(self) -> float:
        return self.heights[0]

    @property
    def grasp_height(self) -> float:
        """Rail target during the dwell, m."""
        return self.heights[2]

    @property
    def top_height(self) -> float:
        return self.heights[-1]

    @property
    def duration(self) -> float:
        return self.times[-1]

    def phase_start(self, phase: str) -> float:
        """Time at which ``phase`` (one of PHASES) begins, s."""
        return self.times[PHASES.index(phase)]

    def phase_end(self, phase: str) -> float:
        return self.times[PHASES.index(phase) + 1]

    def target(self, t: float | npt.ArrayLike) -> float | np.ndarray:
        """Rail target at time(s) ``t`` (s since the episode start), m; held outside."""
        out = np.interp(np.asarray(t, dtype=np.float64), self.times, self.heights)
        return float(out) if np.ndim(out) == 0 else out

    def phase(self, t: float) -> str:
        """Name of the phase at time ``t`` ("hold" after the end)."""
        for i in range(len(PHASES)):
            if t < self.times[i + 1]:
                return PHASES[i]
        return PHASES[-1]

    def sample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """``(times, targets)``, each ``(N,)``, sampled at ``rate_hz`` over the whole profile."""
        if not rate_hz > 0:
            raise TaskError(f"rate_hz must be > 0, got {rate_hz}")
        t = np.arange(0.0, self.duration + 0.5 / rate_hz, 1.0 / rate_hz)
        return t, np.asarray(self.target(t), dtype=np.float64)


def make_rail_profile(
    task: str, seed: int | None = None, *, timing: RailTiming | None = None, variation: RailVariation | None = None
) -> RailProfile:
    """The rail profile of ``task`` for ``seed`` (None: nominal, no variation).

    Start height = object height + the task's start height; grasp height = the task's
    ``grasp_gap_m`` (its ``TaskSpec.timing`` unless ``timing`` is given, varied), within
    [0, start height].
    """
    spec = task_spec(task)
    base = timing or spec.timing
    var = variation or RailVariation()
    if seed is None:
        scale = np.ones(4)
        speed = np.ones(2)
        depth = 0.0
    else:
        # An independent stream per (task, seed) so tasks never share draws.
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, _task_key(spec.name), 1])
        scale = 1.0 + rng.uniform(-var.timing, var.timing, size=4)
        speed = 1.0 + rng.uniform(-var.speed, var.speed, size=2)
        depth = float(rng.uniform(-var.depth_m, var.depth_m))
    start = spec.obj.height + spec.start_height
    grasp = max(0.0, base.grasp_gap_m + depth)
    grasp = min(grasp, start)
    top = min(grasp + base.lift_m, RAIL_TRAVEL_M)
    v_down = min(base.descend_speed * speed[0], RAIL_MAX_SPEED_MPS)
    v_up = min(base.lift_speed * speed[1], RAIL_MAX_SPEED_MPS)
    durations = (
        base.settle_s * scale[0],
        (start - grasp) / v_down,
        base.dwell_s * scale[1],
        (top - grasp) / v_up,
        base.hold_s * scale[2] if base.lift_m > 0 else base.hold_s * scale[3],
    )
    times = np.concatenate([[0.0], np.cumsum(durations)])
    heights = (start, start, grasp, grasp, top, top)
    return RailProfile(spec.name, seed, tuple(float(t) for t in times), tuple(float(h) for h in heights))


def _task_key(name: str) -> int:
    """A stable small integer per task name (not Python's salted hash)."""
    return sum((i + 1) * ord(c) for i, c in enumerate(name))


def latest_dwell_start(task: str | TaskSpec, variation: RailVariation | None = None) -> float:
    """The latest time (s since the episode start) any seed's profile of ``task`` reaches the
    grasp height: slowest settle and descent within ``variation``, deepest grasp height."""
    spec = task_spec(task) if isinstance(task, str) else task
    base = spec.timing
    var = variation or RailVariation()
    start = spec.obj.height + spec.start_height
    grasp = max(0.0, base.grasp_gap_m - var.depth_m)
    v_down = min(base.descend_speed * (1.0 - var.speed), RAIL_MAX_SPEED_MPS)
    return base.settle_s * (1.0 + var.timing) + (start - grasp) / v_down


__all__ = [
    "PHASES",
    "POLICY_FULL_CURL_S",
    "RailProfile",
    "RailTiming",
    "RailVariation",
    "latest_dwell_start",
    "make_rail_profile",
]
