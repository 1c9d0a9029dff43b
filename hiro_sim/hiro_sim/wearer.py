"""The virtual wearer: a scripted operator who wears the hand and performs the paper's tasks (pure).

In TEACH mode the motors are passive and the wearer's fingers, inside the glove, move the
hand's joints (the simulator's glove actuators pull each joint to the wearer's target).  This
module decides those targets, ``(15,)`` radians in canonical order, and the rail target, as a
function of the time since the episode started, the hand's measured joints and the object's
observed pose, the way a person would:

* **approach** (rail ``settle`` / ``descend``, see ``hiro_sim.rail_profile``): hand open in the
  task's pre-shape;
* **close** when the rail reaches the grasp height: each finger flexes toward the task's grasp
  shape (a joint-space synergy), finger by finger with a short human lag; a joint whose
  measured angle lags its target by more than ``contact_lag_rad`` is blocked by the object, so
  the wearer stops advancing it and only squeezes ``squeeze_rad`` beyond where it stopped
  (contact is felt, not scripted);
* **manipulate** (the task's ``TaskSpec.sweep``; foam_rotate: middle, ring and little push the block's
  near end away in repeated strokes so it turns about the vertical; faucet: the little finger's
  regrasp strokes (curl, raise, uncurl beyond a lever, extend) push the cross handle round in
  the unscrewing direction);
* **lift / hold**: keep the grasp while the rail lifts and holds.

Variation, seeded and documented: the rail profile (timing, speeds, grasp height, see
``rail_profile``); the closing duration (``1 + U(-timing_jitter, +timing_jitter)``); each
finger's start lag (``U(0, finger_lag_s)``); the grasp amplitude per joint
(``1 + U(-amplitude_jitter, +amplitude_jitter)``).  The object's pose offset (given, observed
like a human sees it) adapts the grasp: the MCP rolls lean toward the object's lateral offset
(``roll_per_m`` rad per metre, clipped to +-0.15 rad); its reach and yaw are reported but do not
change the script (the hand cannot move sideways on the rail).  Every target is clipped into
hiro_kinematics' joint limits.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, Final, Protocol

import numpy as np
import numpy.typing as npt

from hiro_kinematics.hand_model import HandModel, load_hand_model
from hiro_msgs_py.joints import JOINT_INDEX, NUM_FINGERS, NUM_JOINTS
from hiro_sim.errors import SimConfigError
from hiro_sim.rail_profile import RailProfile, make_rail_profile
from hiro_sim.tasks import task_spec

GLOVE_LAG_S: Final[float] = 0.035
"""How far (in time) the glove's finger trails a moving target in free air, s: the simulator's
glove is a PD with kv/kp = the emulator's ``wearer_tau`` (0.03 s), plus margin."""

STOPPED_FRACTION: Final[float] = 0.3
"""A lagging joint is felt as blocked only while it moves slower than this fraction of the
planned speed (it has stopped against the object)."""

THUMB_JOINTS: Final[np.ndarray] = np.arange(NUM_JOINTS) < JOINT_INDEX["index_mcp_roll"]
"""The thumb's joints (canonical order: the thumb first)."""

MAX_READING_AGE_S: Final[float] = 0.1
"""A joint reading older than this (s of episode time; a starved node on a loaded machine, a
sim far faster than real time) is not used to feel contact: the wearer keeps to the plan."""


@dataclass(frozen=True)
class WearerConfig:
    """How the virtual wearer moves.

    ``close_s``: nominal time to close from the pre-shape to the grasp, s.  ``contact_lag_rad``:
    a joint whose measured angle trails its target by more than this is in contact.
    ``squeeze_rad``: how far beyond the contact angle the wearer keeps pushing (the glove's
    stiffness turns it into grip torque).  ``timing_jitter`` / ``amplitude_jitter``: relative
    half-widths; ``finger_lag_s``: max start lag of a finger, s.  ``roll_per_m``: MCP roll lean
    per metre of lateral object offset, rad/m.  The manipulation strokes are the task's
    ``TaskSpec.sweep``, scaled like the grasp amplitude.
    """

    close_s: float = 1.2
    contact_lag_rad: float = 0.03
    squeeze_rad: float = 0.05
    timing_jitter: float = 0.15
    amplitude_jitter: float = 0.05
    finger_lag_s: float = 0.15
    roll_per_m: float = 4.0

    def __post_init__(self) -> None:
        for name in ("close_s", "contact_lag_rad", "squeeze_rad"):
            if not getattr(self, name) > 0:
                raise SimConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("timing_jitter", "amplitude_jitter"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise SimConfigError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        if self.finger_lag_s < 0 or self.roll_per_m < 0:
            raise SimConfigError(f"finger_lag_s and roll_per_m must be >= 0, got {self}")


@dataclass(frozen=True)
class ObjectOffset:
    """Where the object is relative to its nominal pose, as the wearer sees it: ``lateral``
    (m, toward the thumb side of the hand positive), ``reach`` (m, toward the fingertips),
    ``yaw`` (rad about the vertical)."""

    lateral: float = 0.0
    reach: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.lateral, self.reach, self.yaw)):
            raise SimConfigError(f"object offset must be finite, got {self}")


@dataclass(frozen=True)
class WearerCommand:
    """One instant of the wearer's motion: ``joint_targets`` (15,) rad, ``rail_target`` m,
    the ``phase`` name and ``contact`` (15,) bool (joints the wearer feels blocked)."""

    joint_targets: np.ndarray
    rail_target: float
    phase: str
    contact: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS, dtype=bool))


def _smooth(x: np.ndarray | float) -> np.ndarray:
    """Minimum-jerk ramp 0 -> 1 over x in [0, 1] (clipped outside)."""
    s = np.clip(x, 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


class VirtualWearer:
    """The scripted operator for one episode of ``task`` (one owner; not thread-safe).

    ``command(t, measured)`` gives the targets at ``t`` s after the episode start; pass the
    hand's measured joints (``(15,)`` rad) to close on contact, or None for the open-loop plan
    (which :meth:`planned_targets` returns).
    """

    def __init__(
        self,
        task: str,
        seed: int | None = 0,
        offset: ObjectOffset | None = None,
        config: WearerConfig | None = None,
        hand: HandModel | None = None,
    ) -> None:
        self.spec = task_spec(task)
        self.task = task
        self.seed = seed
        self.offset = offset or ObjectOffset()
        self.config = config or WearerConfig()
        hand = hand or load_hand_model()
        self.lower, self.upper = hand.lower_limits, hand.upper_limits
        self.rail: RailProfile = make_rail_profile(task, seed)
        cfg = self.config
        synergy = self.spec.synergy
        if seed is None:
            close_scale, lags, amp = 1.0, np.zeros(NUM_FINGERS), np.ones(NUM_JOINTS)
            self.amplitude_scale = 1.0
        else:
            rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 7, len(task)])
            close_scale = 1.0 + rng.uniform(-cfg.timing_jitter, cfg.timing_jitter)
            lags = rng.uniform(0.0, cfg.finger_lag_s, NUM_FINGERS)
            amp = 1.0 + rng.uniform(-cfg.amplitude_jitter, cfg.amplitude_jitter, NUM_JOINTS)
        self.amplitude_scale = float(np.mean(amp))
        self.close_s = (self.spec.close_s or cfg.close_s) * close_scale
        self.finger_lags = np.repeat(lags, 3)  # (15,) per joint
        lean = float(np.clip(cfg.roll_per_m * self.offset.lateral, -0.15, 0.15))
        roll = np.zeros(NUM_JOINTS)
        roll[0::3] = lean
        self.open = self._clip(synergy.open)
        self.close = self._clip(synergy.close * amp + roll)
        self.close_start = self.rail.phase_start("dwell")
        self.reset()

    def reset(self) -> None:
        """Forget felt contacts (start the episode again)."""
        self._frozen = np.full(NUM_JOINTS, np.nan)  # contact angle + squeeze, rad
        self._sent: list[tuple[float, np.ndarray]] = []  # (t, targets sent), t increasing
        self._last_reading: tuple[float, np.ndarray] | None = None  # (t, measured (15,))

    def _clip(self, q: npt.ArrayLike) -> np.ndarray:
        return np.clip(np.asarray(q, dtype=np.float64), self.lower, self.upper)

    @property
    def duration(self) -> float:
        """Length of the episode, s (the rail profile's)."""
        return self.rail.duration

    # ------------------------------------------------------------------ open-loop plan
    def closure(self, t: float) -> np.ndarray:
        """``(15,)`` closing fraction in [0, 1] of each joint at ``t``: minimum-jerk, except
        for the hooks (``TaskSpec.hook``), curled at a constant speed (``tasks.hook``)."""
        x = (t - self.close_start - self.finger_lags) / self.close_s
        return np.clip(x, 0.0, 1.0) if self.spec.hook else _smooth(x)

    def planned_targets(self, t: float) -> np.ndarray:
        """``(15,)`` rad: the wearer's plan at ``t`` when nothing blocks the fingers."""
        a = self.closure(t)
        q = self.open + a * (self.close - self.open)
        return self._clip(self._manipulation(t, q))

    def _manipulation(self, t: float, grasp: np.ndarray) -> np.ndarray:
        """The grasp ``(15,)`` rad with the sweeping fingers moved along the task's sweep at
        ``t`` (unchanged outside the dwell's manipulation window)."""
        sweep = self.spec.sweep
        if sweep is None:
            return grasp
        start = self.close_start + self.close_s + self.config.finger_lag_s
        end = self.rail.phase_end("dwell")
        if not start < t < end:
            return grasp
        out = grasp.copy()
        n_seg = len(sweep.keyframes) + 1
        pos = (t - start) / (end - start) * sweep.cycles * n_seg
        seg = int(pos) % n_seg
        s = float(_smooth(pos - math.floor(pos)))
        for finger in sweep.fingers:
            j = JOINT_INDEX[f"{finger}_mcp_roll"]
            poses = [grasp[j : j + 3]] + [
                np.radians(k) * (1.0, self.amplitude_scale, self.amplitude_scale) for k in sweep.keyframes
            ]
            a, b = poses[seg], poses[(seg + 1) % n_seg]
            out[j : j + 3] = a + s * (b - a)
        return out

    def script(self, rate_hz: float = 50.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The open-loop plan sampled at ``rate_hz``: times ``(N,)`` s, joint targets
        ``(N, 15)`` rad and rail targets ``(N,)`` m."""
        times, rail = self.rail.sample(rate_hz)
        joints = np.stack([self.planned_targets(float(t)) for t in times])
        return times, joints, rail

    # ---------------------------------------------------------------- closed loop
    def command(
        self, t: float, measured: npt.ArrayLike | None = None, measured_t: float | None = None
    ) -> WearerCommand:
        """Targets at ``t`` s since the episode start, closing on contact when ``measured``
        (``(15,)`` rad, the hand's joint states) is given.  ``measured_t``: when ``measured``
        was sampled, s since the episode start (default ``t``); the felt lag is taken against
        the plan at that instant, so a late reading (DDS latency, a sim running faster than
        real time) is not mistaken for contact."""
        plan = self.planned_targets(t)
        closing = self.closure(t) > 0.0
        tm = t if measured_t is None else min(float(measured_t), t)
        if measured is not None and self.spec.sweep is None and t - tm <= MAX_READING_AGE_S:
            q = np.asarray(measured, dtype=np.float64).reshape(NUM_JOINTS)
            plan_m = self.planned_targets(tm)
            # Flexing joints only: a blocked flexion is felt as contact.
            # The glove trails a moving target by about speed * GLOVE_LAG_S even in free air;
            # only lag beyond that is the object pushing back.
            # Compare with what the glove was actually asked GLOVE_LAG_S before the reading
            # (the targets sent, which trail the plan when commands are sparse), else the plan.
            dt = 0.02
            speed = np.abs(plan_m - self.planned_targets(max(0.0, tm - dt))) / dt
            sent = self._sent_target(tm - GLOVE_LAG_S)
            lag = sent - q if sent is not None else plan_m - q - speed * GLOVE_LAG_S
            # A blocked finger also stops: a reading that lags only because it is late (the
            # finger still moves at about the planned speed) is not contact.
            moving = np.zeros(NUM_JOINTS, dtype=bool)
            if self._last_reading is not None and tm - self._last_reading[0] > 1e-4:
                v = (q - self._last_reading[1]) / (tm - self._last_reading[0])
                moving = v > STOPPED_FRACTION * speed
            if self._last_reading is None or tm > self._last_reading[0]:
                self._last_reading = (tm, q.copy())
            felt = closing & np.isnan(self._frozen) & (lag > self.config.contact_lag_rad) & ~moving
            felt &= np.arange(NUM_JOINTS) % 3 != 0
            if self.spec.hook:  # a hook closes to the limits whatever is felt; the thumb feels
                felt &= THUMB_JOINTS
            self._frozen[felt] = q[felt] + self.config.squeeze_rad
        frozen = np.isfinite(self._frozen)
        targets = self._clip(np.where(frozen, np.minimum(plan, self._frozen), plan))
        if not self._sent or t > self._sent[-1][0]:
            self._sent.append((t, targets))
        return WearerCommand(targets, float(self.rail.target(t)), self.phase(t), frozen.copy())

    def _sent_target(self, t: float) -> np.ndarray | None:
        """The last targets this wearer sent at or before ``t`` (s), None before the first."""
        times = [s[0] for s in self._sent]
        i = bisect.bisect_right(times, t)
        return self._sent[i - 1][1] if i > 0 else None

    def phase(self, t: float) -> str:
        """Human-readable phase: approaching, grasping, rotating/unscrewing, lifting, holding."""
        rail_phase = self.rail.phase(t)
        if rail_phase in ("settle", "descend"):
            return "approaching"
        if rail_phase == "dwell":
            sweep = self.spec.sweep
            if sweep is not None and t > self.close_start + self.close_s:
                return sweep.phase
            return "grasping"
        return "lifting" if rail_phase == "lift" else "holding"


def offset_from_world(
    task: str,
    observed_xyz: npt.ArrayLike,
    observed_yaw: float,
    nominal_xyz: npt.ArrayLike,
    palm_rotation: npt.ArrayLike,
) -> ObjectOffset:
    """The wearer's view of the object: world offset from its nominal place, expressed in the
    hand's terms.  ``palm_rotation``: ``(3, 3)`` palm frame in world (columns = palm axes);
    palm +y is the thumb side, +x the fingers' direction."""
    task_spec(task)  # TaskError for an unknown task
    delta = np.asarray(observed_xyz, dtype=np.float64) - np.asarray(nominal_xyz, dtype=np.float64)
    rot = np.asarray(palm_rotation, dtype=np.float64).reshape(3, 3)
    in_palm = rot.T @ delta
    return ObjectOffset(lateral=float(in_palm[1]), reach=float(in_palm[0]), yaw=float(observed_yaw))


def yaw_of(quat_wxyz: npt.ArrayLike) -> float:
    """Yaw (rad, about world z) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in np.asarray(quat_wxyz).reshape(4))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


__all__ = [
    "EpisodeResult",
    "ObjectOffset",
    "PlannedEpisode",
    "VirtualWearer",
    "WearerCommand",
    "WearerConfig",
    "episode_plan",
    "offset_from_world",
    "run_episode",
    "yaw_of",
]


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome of an in-process wearer episode: success, the detector's detail, the simulated
    duration (s) and the number of wearer commands sent."""

    task: str
    seed: int | None
    success: bool
    detail: str
    duration: float
    commands: int


def run_episode(
    runner: HandSimRunnerLike,
    wearer: VirtualWearer,
    command_rate_hz: float = 100.0,
    trace: list[tuple[float, np.ndarray, float]] | None = None,
) -> EpisodeResult:
    """Drive ``runner`` (a ``hiro_sim.sim_runner.HandSimRunner`` reset to the wearer's task)
    in TEACH mode with ``wearer`` in-process until the episode ends, like the ``wearer`` node
    does over ROS: the wearer reads the potentiometer joints (``runner.measured``), sends
    finger targets and the rail target at ``command_rate_hz`` (simulated time).
    ``trace``, when given, receives ``(t, measured (15,), rail position)`` per command.
    """
    if not command_rate_hz > 0:
        raise SimConfigError(f"command_rate_hz must be > 0, got {command_rate_hz}")
    sim = runner.sim
    runner.set_mode(1)  # TEACH (hiro_driver.controller.Mode.TEACH)
    period = 1.0 / command_rate_hz
    t0 = sim.time
    commands = 0
    wearer.reset()
    while sim.time - t0 < wearer.duration:
        t = sim.time - t0
        measured = runner.measured
        cmd = wearer.command(t, measured)
        runner.set_wearer_targets(cmd.joint_targets)
        sim.set_rail_target(cmd.rail_target)
        runner.run_for(period, keep_alive=False)
        commands += 1
        if trace is not None:
            trace.append((t, np.asarray(measured).copy(), sim.rail_state().position))
    status = sim.task_status()
    return EpisodeResult(wearer.task, wearer.seed, bool(status.success), status.detail, sim.time - t0, commands)


class HandSimRunnerLike(Protocol):  # pragma: no cover - typing aid only
    """The part of ``hiro_sim.sim_runner.HandSimRunner`` that :func:`run_episode` uses."""

    sim: Any

    @property
    def measured(self) -> np.ndarray: ...

    def set_mode(self, mode: int) -> None: ...
    def set_wearer_targets(self, targets: npt.ArrayLike) -> None: ...
    def run_for(self, seconds: float, *, keep_alive: bool = True) -> None: ...


@dataclass(frozen=True)
class PlannedEpisode:
    """One episode the wearer will demonstrate: task, 1-based index within the task, count
    of the task's episodes, and the seed of the object pose and of the wearer's variation."""

    task: str
    index: int
    count: int
    seed: int


def episode_plan(tasks: list[str] | tuple[str, ...], episodes_per_task: int, seed: int) -> list[PlannedEpisode]:
    """Every (task, episode) in order with its seed: ``seed * 1000 + 100 * task_number + k``
    (never 0, which ``select_task`` reads as 'draw one')."""
    for task in tasks:
        task_spec(task)  # TaskError for an unknown task
    if episodes_per_task < 1:
        raise SimConfigError(f"episodes_per_task must be >= 1, got {episodes_per_task}")
    if seed < 0:
        raise SimConfigError(f"seed must be >= 0, got {seed}")
    plan = []
    for t_index, task in enumerate(tasks):
        for k in range(episodes_per_task):
            s = (seed * 1000 + 100 * t_index + k + 1) & 0xFFFFFFFF
            plan.append(PlannedEpisode(task, k + 1, episodes_per_task, s or 1))
    return plan
