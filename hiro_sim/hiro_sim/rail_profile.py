"""The rail's motion in the paper's behaviour-cloning set-up, per task (pure).

The single source of truth for how the carriage moves during an episode: the virtual wearer
follows it when it records demonstrations, and the closed-loop policy evaluation replays it
(the policy only moves the fingers; the rail is scripted, as on the real rig).

Paper, Sec. V-B: "The HIRO Hand is positioned 100 mm above the object and lowered until the
object is in contact."  So an episode is, in rail coordinates (``rail`` joint of the scene,
metres; 0 = the open hand's lowest point on the table top, see ``model_builder.SceneLayout``)::

    settle   hold the start height  (object height + hiro_msgs_py.tasks.APPROACH_HEIGHT_M,
             or + task_scenes.CLOSE_START_HEIGHT_M for foam_rotate)
    descend  down to the grasp height (the task's ``grasp_gap_m``: how high the open hand's
             lowest point stays above the table when it grips) at the descent speed
    dwell    hold while the fingers close (and, for foam_rotate / faucet, manipulate)
    lift     up by lift_m at the lift speed (0 for foam_rotate and faucet: nothing to lift)
    hold     hold the top so the success detector can see the object held (2 s needed)

Variation (seeded, documented, all uniform): every phase duration is scaled by
``1 + U(-timing, +timing)``, the descent and lift speeds by ``1 + U(-speed, +speed)``, and the
grasp height shifted by ``U(-depth_m, +depth_m)`` (never below 0).  The same (task, seed)
always gives the same profile; ``seed=None`` gives the nominal profile.  Speeds never exceed
the carriage's ``task_scenes.RAIL_MAX_SPEED_MPS``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
from hiro_msgs_py.joints import JOINT_STEP_RAD
from hiro_msgs_py.tasks import CAMERA_RATE_HZ

from hiro_sim.errors import TaskError
from hiro_sim.task_scenes import RAIL_MAX_SPEED_MPS, RAIL_TRAVEL_M, task_spec

PHASES: Final[tuple[str, ...]] = ("settle", "descend", "dwell", "lift", "hold")
"""The phases of every profile, in order (a phase may last 0 s)."""


@dataclass(frozen=True)
class RailTiming:
    """Nominal timing of one task's profile.

    ``settle_s``, ``dwell_s``, ``hold_s``: phase durations, s.  ``descend_speed`` and
    ``lift_speed``: m/s (<= RAIL_MAX_SPEED_MPS).  ``grasp_gap_m``: the rail target while the
    fingers close, m (the gap between the open hand's lowest point and the table; the scenes
    mount the hand beside the object, so the gap is small for every object).
    ``lift_m``: how far the carriage rises after the dwell (0: no lift).
    """

    settle_s: float = 0.5
    descend_speed: float = 0.035
    grasp_gap_m: float = 0.008
    dwell_s: float = 2.0
    lift_m: float = 0.060
    lift_speed: float = 0.030
    hold_s: float = 3.0

    def __post_init__(self) -> None:
        for name in ("settle_s", "dwell_s", "hold_s", "lift_m", "grasp_gap_m"):
            if not getattr(self, name) >= 0.0:
                raise TaskError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("descend_speed", "lift_speed"):
            value = getattr(self, name)
            if not 0.0 < value <= RAIL_MAX_SPEED_MPS:
                raise TaskError(f"{name} must be in (0, {RAIL_MAX_SPEED_MPS}] m/s, got {value}")


@dataclass(frozen=True)
class RailVariation:
    """Half-widths of the seeded variation: relative ``timing`` and ``speed``, ``depth_m``."""

    timing: float = 0.15
    speed: float = 0.15
    depth_m: float = 0.003

    def __post_init__(self) -> None:
        if not (0.0 <= self.timing < 1.0 and 0.0 <= self.speed < 1.0 and self.depth_m >= 0.0):
            raise TaskError(f"variation must have 0 <= timing, speed < 1 and depth_m >= 0, "
                            f"got {self}")


POLICY_FULL_CURL_S: Final[float] = math.radians(90.0) / (JOINT_STEP_RAD * CAMERA_RATE_HZ)
"""How long a behaviour-cloning policy needs to curl a joint through 90 degrees, s: one
``JOINT_STEP_RAD`` step per camera frame (6 s at 1 degree and 15 Hz)."""

HOOK_DWELL_S: Final[float] = 1.25 * POLICY_FULL_CURL_S + 1.0
"""Rail dwell of the hook tasks (cup, wire ball, foam; ``wearer.HOOK_TASKS``), s: long enough
for a behaviour-cloning policy to curl the hook fully (POLICY_FULL_CURL_S, with the wearer's
own timing variation on top) and settle 1 s; a shorter dwell lifts a half-hooked mug."""

TASK_TIMING: Final[dict[str, RailTiming]] = {
    # The egg-crate foam (80 mm tall): 4 mm up, all four fingers (13-67 mm above the hand's
    # lowest point) hook its lip, and curl as slowly as around the mug's handle.
    "foam_grasp": RailTiming(grasp_gap_m=0.004, dwell_s=HOOK_DWELL_S),
    "cup": RailTiming(grasp_gap_m=0.020, dwell_s=HOOK_DWELL_S),
    # The hand comes down to the table (the middle and ring fingers at the ball's equator)
    # and hooks the nearest wire as slowly as the mug's handle.
    "wire_ball": RailTiming(grasp_gap_m=0.0, dwell_s=HOOK_DWELL_S),
    # Starts 10 mm above the foam; descends onto it, rotates it during a long dwell, no lift.
    # The hand comes down to the table (gap 0): the little and ring fingers at the block's
    # lower and upper half, the middle finger at its top edge.
    "foam_rotate": RailTiming(settle_s=0.3, descend_speed=0.02, grasp_gap_m=0.0, dwell_s=6.0,
                              lift_m=0.0, hold_s=1.0),
    # Down until the little finger is at the cross handle's levers (89 mm: the lever centre
    # 102 mm above the table minus the little finger's 13 mm above the hand's lowest point);
    # unscrew during the dwell (regrasp strokes), no lift.
    "faucet": RailTiming(grasp_gap_m=0.089, dwell_s=8.0, lift_m=0.0, hold_s=1.0),
    "tennis_ball": RailTiming(dwell_s=2.0),
    # 3 kg: close slowly and firmly, lift slowly.
    "bottle_lift": RailTiming(grasp_gap_m=0.015, dwell_s=3.0, lift_m=0.040,
                              lift_speed=0.015),
}
"""Nominal timing per simulator task (every task of task_scenes.TASKS)."""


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


def make_rail_profile(task: str, seed: int | None = None, *,
                      timing: RailTiming | None = None,
                      variation: RailVariation | None = None) -> RailProfile:
    """The rail profile of ``task`` for ``seed`` (None: nominal, no variation).

    Start height = object height + the task's start height (task_scenes); grasp height =
    the task's ``grasp_gap_m`` (varied), within [0, start height].
    """
    spec = task_spec(task)
    base = timing or TASK_TIMING.get(spec.name)
    if base is None:
        raise TaskError(f"no rail timing for task {spec.name!r}; known: {sorted(TASK_TIMING)}")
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
    return RailProfile(spec.name, seed, tuple(float(t) for t in times),
                       tuple(float(h) for h in heights))


def _task_key(name: str) -> int:
    """A stable small integer per task name (not Python's salted hash)."""
    return sum((i + 1) * ord(c) for i, c in enumerate(name))


def latest_dwell_start(task: str, variation: RailVariation | None = None) -> float:
    """The latest time (s since the episode start) any seed's profile of ``task`` reaches the
    grasp height: slowest settle and descent within ``variation``, deepest grasp height."""
    spec = task_spec(task)
    base = TASK_TIMING[spec.name]
    var = variation or RailVariation()
    start = spec.obj.height + spec.start_height
    grasp = max(0.0, base.grasp_gap_m - var.depth_m)
    v_down = min(base.descend_speed * (1.0 - var.speed), RAIL_MAX_SPEED_MPS)
    return base.settle_s * (1.0 + var.timing) + (start - grasp) / v_down
