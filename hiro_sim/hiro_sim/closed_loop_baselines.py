"""The closed-loop evaluation's baselines: what each commands at an episode time (pure: no ROS).

Every baseline plays the same seeds as the policy, with the same rail profile
(``hiro_sim.rail_profile``), and commands the fingers as a function of the time since the
episode started only, so a lockstep episode of it is deterministic:

* ``never_step``: POSITION mode, no step (in lockstep it answers every frame with an empty
  JointStep, so the simulator does not wait for it); the hand stays open.
* ``replay`` (the paper's method 1, open-loop replay): POSITION mode, ``joint_command`` targets
  from the *nearest* successful demonstration of the task: the one whose object placement
  (``hiro_sim.objects.sample_pose`` of its seed, read from the bag's ``hiro.notes``
  "seed N") is closest to the episode's, distance ``hypot(dx, dy, PLACEMENT_YAW_M * dyaw)``.
  Its recorded ``joint_states`` are replayed time-warped phase by phase onto this episode's
  rail profile (its own profile is the demonstration seed's), so the fingers close when this
  episode's rail reaches the grasp height.  The demonstration's episode start is found from
  its recorded ``rail/state``: the first sample that crosses down through
  ``DESCENT_MARK_M`` below the start height lies that far into the descent (the carriage
  may rise to the start height first, from the previous episode's position).
* ``wearer``: TEACH mode, the virtual wearer's open-loop plan
  (``VirtualWearer.planned_targets``; the object offset it would see, from the seed's pose)
  on ``wearer/joint_targets``: the demonstrator itself, the ceiling.  Open-loop (it does not
  feel contact from ``joint_states``, whose arrival would depend on the load): it squeezes
  to its full grasp shape.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Protocol

import numpy as np

from hiro_bc.episode_reader import find_episodes, read_episode_info, read_joint_states
from hiro_bc.errors import EpisodeError
from hiro_interfaces.srv import SetMode
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py import topics
from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim.objects import sample_pose
from hiro_sim.rail_profile import PHASES, RailProfile, make_rail_profile
from hiro_sim.scene_layout import PALM_MOUNT_ROT, SceneLayout
from hiro_sim.tasks import task_spec
from hiro_sim.wearer import VirtualWearer, offset_from_world
from hiro_teach import bag_io
from hiro_teach.errors import BagError

POSITION: Final = SetMode.Request.MODE_POSITION
TEACH: Final = SetMode.Request.MODE_TEACH

PLACEMENT_YAW_M: Final = 0.03
"""Metres of placement distance per radian of yaw difference (about the objects' radius)."""

DESCENT_MARK_M: Final = 0.002
"""How far below its start height the recorded rail must be to mark the descent, m."""

_SEED = re.compile(r"seed (\d+)")


class Baseline(Protocol):
    """A baseline's commands: ``mode`` (SetMode) and ``command(t)`` -> (topic, joint array)
    at ``t`` s since the episode start, or None (nothing to send)."""

    mode: int

    def command(self, t: float) -> tuple[str, np.ndarray] | None: ...


class NeverStep:
    mode = POSITION

    def command(self, t: float) -> tuple[str, np.ndarray] | None:
        return topics.JOINT_STEP, np.zeros(NUM_JOINTS, dtype=bool)


class WearerPlan:
    """The virtual wearer's open-loop finger plan for (task, seed)."""

    mode = TEACH

    def __init__(self, task: str, seed: int) -> None:
        hand = load_hand_model()
        spec = task_spec(task)
        pose = sample_pose(spec.obj, seed)
        nominal = np.asarray(SceneLayout.for_task(hand, spec).tracked_pos, dtype=np.float64)
        seen = nominal + (pose.dx, pose.dy, 0.0)
        offset = offset_from_world(task, seen, spec.obj.yaw + pose.yaw, nominal, PALM_MOUNT_ROT)
        self.wearer = VirtualWearer(task, seed, offset, hand=hand)

    def command(self, t: float) -> tuple[str, np.ndarray] | None:
        return topics.WEARER_TARGETS, self.wearer.planned_targets(t)


@dataclass(frozen=True)
class Demonstration:
    """One recorded successful demonstration: its bag, seed, placement and joint trajectory
    (``times`` s since its episode start, ``positions`` ``(M, 15)`` rad)."""

    path: Path
    task: str
    seed: int
    placement: tuple[float, float, float]  # dx, dy (m), yaw (rad)
    rail: RailProfile
    times: np.ndarray
    positions: np.ndarray


def placement(task: str, seed: int) -> tuple[float, float, float]:
    """The object's placement offset (dx, dy, yaw) that ``seed`` gives in ``task``."""
    p = sample_pose(task_spec(task).obj, seed)
    return (p.dx, p.dy, p.yaw)


def placement_distance(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1], PLACEMENT_YAW_M * (a[2] - b[2]))


def episode_start_s(rail_stamps_s: np.ndarray, rail_positions: np.ndarray, profile: RailProfile) -> float:
    """The recorded episode's start (same clock as ``rail_stamps_s``) from its rail samples
    and the profile it followed (see the module docstring)."""
    high = rail_positions >= profile.start_height - DESCENT_MARK_M
    below = np.flatnonzero(~high[1:] & high[:-1]) + 1  # crossings down through the mark
    if below.size == 0:
        raise EpisodeError("the recorded rail never descends: not a demonstration of the profile")
    t_settle, t_grasp = profile.phase_start("descend"), profile.phase_start("dwell")
    speed = (profile.start_height - profile.grasp_height) / max(t_grasp - t_settle, 1e-9)
    return float(rail_stamps_s[below[0]]) - t_settle - DESCENT_MARK_M / max(speed, 1e-9)


def warp(t: float, src: RailProfile, dst: RailProfile) -> float:
    """The time in ``dst``'s episode at the same phase and fraction of phase as ``t`` in ``src``'s."""
    if t >= src.duration:
        return dst.duration + (t - src.duration)
    for i in range(len(PHASES)):
        a, b = src.times[i], src.times[i + 1]
        if t < b:
            frac = (t - a) / (b - a) if b > a else 0.0
            return dst.times[i] + max(frac, 0.0) * (dst.times[i + 1] - dst.times[i])
    return dst.duration  # pragma: no cover - t < duration ends the loop


def load_demonstration(path: Path) -> Demonstration:
    """Read one demonstration bag (EpisodeError with the reason when it cannot be used)."""
    info = read_episode_info(path)
    m = _SEED.search(info.custom_data.get("hiro.notes", ""))
    if m is None:
        raise EpisodeError(f"{path}: no 'seed N' in hiro.notes: its object placement is unknown")
    seed = int(m.group(1))
    rail = make_rail_profile(info.task, seed)
    stamps, positions = read_joint_states(path)
    with bag_io.open_episode(path) as episode:
        topic = episode.resolve_topic(topics.RAIL_STATE)
        if topic is None:
            raise EpisodeError(f"{path}: no {topics.RAIL_STATE} recorded: cannot align the replay")
        rail_t, rail_q = [], []
        for msg in episode.messages([topic]):
            rail_t.append(int(msg.msg.header.stamp.sec) + int(msg.msg.header.stamp.nanosec) * 1e-9)
            rail_q.append(float(msg.msg.position[0]))
    t0 = episode_start_s(np.asarray(rail_t), np.asarray(rail_q), rail)
    if len(stamps) < 2:
        raise EpisodeError(f"{path}: fewer than 2 joint_states")
    return Demonstration(path, info.task, seed, placement(info.task, seed), rail, stamps * 1e-9 - t0, positions)


class DemoLibrary:
    """The successful demonstrations under ``root`` (bags of ``hiro_teach``), by task."""

    def __init__(self, root: Path, tasks: list[str]) -> None:
        self.by_task: dict[str, list[Demonstration]] = {t: [] for t in tasks}
        problems = []
        for path in find_episodes([Path(root)]):
            info = read_episode_info(path)
            if info.task in self.by_task and info.success == "true":
                try:
                    self.by_task[info.task].append(load_demonstration(path))
                except (EpisodeError, BagError) as err:
                    problems.append(str(err))
        empty = [t for t, demos in self.by_task.items() if not demos]
        if empty:
            extra = f" ({'; '.join(problems[:3])})" if problems else ""
            raise EpisodeError(f"{root}: no usable successful demonstration of {empty}{extra}")

    def nearest(self, task: str, seed: int) -> Demonstration:
        target = placement(task, seed)
        return min(self.by_task[task], key=lambda d: (placement_distance(d.placement, target), str(d.path)))


class Replay:
    """The nearest demonstration's joint trajectory, warped onto this episode's profile."""

    mode = POSITION

    def __init__(self, demo: Demonstration, rail: RailProfile) -> None:
        self.demo, self.rail = demo, rail

    def command(self, t: float) -> tuple[str, np.ndarray] | None:
        d = self.demo
        td = warp(t, self.rail, d.rail)
        q = np.array([np.interp(td, d.times, d.positions[:, j]) for j in range(NUM_JOINTS)])
        return topics.JOINT_COMMAND, q


def make_baseline(name: str, task: str, seed: int, rail: RailProfile, demos: DemoLibrary | None) -> Baseline:
    """The baseline ``name`` (one of ``hiro_bc.closed_loop.BASELINES``) for one episode."""
    if name == "never_step":
        return NeverStep()
    if name == "wearer":
        return WearerPlan(task, seed)
    if name == "replay":
        if demos is None:
            raise EpisodeError("the replay baseline needs demonstrations (-p demonstrations:=DIR)")
        return Replay(demos.nearest(task, seed), rail)
    raise ValueError(f"unknown baseline {name!r}")
