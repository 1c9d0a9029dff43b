"""Closed-loop evaluation in simulation: the episode loop's specification and the results table.

Pure: no ROS, no simulator.  The simulator side plugs in through one hook, an
``EpisodeRunner``: a callable that takes an ``EpisodeSpec`` and plays that episode, then
returns an ``EpisodeResult``.  ``hiro_sim.closed_loop_node`` (``ros2 run hiro_sim closed_loop``)
is the runner against the ``hiro_sim sim`` node.  For each paper task the runner is expected to

1. select the task in the simulator (``select_task``) and reset it with ``spec.seed``;
   the hand starts open, 100 mm above the object (the scene's start height);
2. start the policy under test (``spec.policy``: a checkpoint driving ``hiro_bc policy``,
   or the ``never_step`` baseline that publishes nothing) and let it drive the fingers from
   the camera, while it streams the rail target ``spec.rail.target(t)``: the rail motion
   comes from ``hiro_sim.rail_profile`` (the same profile the virtual wearer follows when it
   records the demonstrations: settle, descend until the object is between the fingers, dwell,
   lift, hold), never from a second profile written here;
3. at the end of the profile ask the simulator's success detector (``task_status``) and return
   its verdict.

``evaluate`` runs the specs, ``success_table`` aggregates them beside the paper's rates
(``hiro_msgs_py.tasks.PAPER_BC_SUCCESS``), and ``to_markdown``/``to_csv``/``plot_success``
(or ``write_report``, all three) write the table and a bar plot.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from hiro_msgs_py.tasks import BC_TASKS, CAMERA_RATE_HZ, PAPER_BC_SUCCESS

NEVER_STEP = "never_step"
"""The baseline policy: publishes no step, so the hand never closes."""


class RailMotion(Protocol):
    """What the evaluation needs of a rail profile (``hiro_sim.rail_profile.RailProfile``)."""

    @property
    def duration(self) -> float:
        """Length of the episode, s."""

    @property
    def start_height(self) -> float:
        """Rail target at t = 0, m."""

    def target(self, t: float) -> float | np.ndarray:
        """Rail target at ``t`` s since the episode start, m (a float for a float ``t``)."""


RailSource = Callable[[str, int], RailMotion]
"""``(task, seed) -> rail profile``: ``hiro_sim.rail_profile.make_rail_profile``."""


class EvaluationAborted(Exception):
    """Raised by a runner when no further episode can run (the simulator is gone); ``evaluate``
    lets it through instead of scoring a failed episode."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: ``task`` (a paper task), ``episode`` (0-based within the task), ``seed``
    (object pose and rail variation; the same for every policy), ``policy`` (a checkpoint path
    or NEVER_STEP), ``rail`` (the rail motion, from ``hiro_sim.rail_profile``) and the camera
    rate the policy runs at, Hz."""

    task: str
    episode: int
    seed: int
    policy: str  # a checkpoint path, or NEVER_STEP
    rail: RailMotion
    camera_rate_hz: float = CAMERA_RATE_HZ

    def __post_init__(self) -> None:
        if self.task not in PAPER_BC_SUCCESS:
            raise ValueError(f"unknown task {self.task!r}; expected one of {BC_TASKS}")
        if not self.seed > 0:
            raise ValueError(f"seed must be > 0 (0 makes the simulator draw one), got {self.seed}")
        if not self.policy:
            raise ValueError("policy must be a checkpoint path or NEVER_STEP, got ''")
        if not self.rail.duration > 0:
            raise ValueError(f"the rail motion must last > 0 s, got {self.rail.duration}")
        if not self.camera_rate_hz > 0:
            raise ValueError(f"camera_rate_hz must be > 0, got {self.camera_rate_hz}")

    @property
    def duration_s(self) -> float:
        """Simulated length of the episode, s (the rail profile's)."""
        return float(self.rail.duration)


@dataclass(frozen=True)
class EpisodeResult:
    spec: EpisodeSpec
    success: bool
    duration_s: float
    steps_published: int = 0
    note: str = ""


EpisodeRunner = Callable[[EpisodeSpec], EpisodeResult]
"""The simulator hook (see the module docstring)."""


def episode_specs(
    policies: dict[str, str],
    rail: RailSource,
    tasks: Sequence[str] = BC_TASKS,
    episodes_per_task: int = 10,
    seed: int = 1,
    camera_rate_hz: float = CAMERA_RATE_HZ,
) -> list[EpisodeSpec]:
    """Specs for every (policy label -> policy) x task x episode, policy by policy.  Episode e
    of task number i gets seed ``seed * 10000 + 100 * i + e + 1`` (uint32) for every policy, so
    policies are compared on the same scenes and the same rail motion ``rail(task, seed)``."""
    if episodes_per_task < 1:
        raise ValueError(f"episodes_per_task must be >= 1, got {episodes_per_task}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    unknown = [t for t in tasks if t not in PAPER_BC_SUCCESS]
    if not tasks or unknown:
        raise ValueError(f"tasks must be a non-empty list of {list(BC_TASKS)}, got {list(tasks)}")
    seeds = {
        (t, e): ((seed * 10_000 + 100 * i + e + 1) & 0xFFFFFFFF) or 1
        for i, t in enumerate(tasks)
        for e in range(episodes_per_task)
    }
    motions = {key: rail(key[0], s) for key, s in seeds.items()}
    return [
        EpisodeSpec(task=t, episode=e, seed=seeds[t, e], policy=p, rail=motions[t, e], camera_rate_hz=camera_rate_hz)
        for p in policies.values()
        for t in tasks
        for e in range(episodes_per_task)
    ]


def evaluate(
    specs: Sequence[EpisodeSpec], runner: EpisodeRunner, progress: Callable[[EpisodeResult], None] | None = None
) -> list[EpisodeResult]:
    """Run every spec; a runner error counts as a failed episode with the error as its note
    (``EvaluationAborted`` stops the run)."""
    results = []
    for spec in specs:
        try:
            result = runner(spec)
        except EvaluationAborted:
            raise
        except Exception as err:  # one broken episode must not lose the others' results
            result = EpisodeResult(spec, False, 0.0, note=f"error: {type(err).__name__}: {err}")
        results.append(result)
        if progress is not None:
            progress(result)
    return results


@dataclass(frozen=True)
class TaskRow:
    task: str
    paper: float
    counts: dict[str, tuple[int, int]]  # policy label -> (successes, episodes)

    def rate(self, label: str) -> float:
        s, n = self.counts.get(label, (0, 0))
        return s / n if n else float("nan")


def success_table(results: Sequence[EpisodeResult], labels: dict[str, str]) -> list[TaskRow]:
    """One row per task (paper order) with successes/episodes per policy label."""
    by_policy = {policy: label for label, policy in labels.items()}
    tasks = [t for t in BC_TASKS if any(r.spec.task == t for r in results)]
    rows = []
    for task in tasks:
        counts: dict[str, tuple[int, int]] = {label: (0, 0) for label in labels}
        for r in results:
            if r.spec.task == task and r.spec.policy in by_policy:
                label = by_policy[r.spec.policy]
                s, n = counts[label]
                counts[label] = (s + int(r.success), n + 1)
        rows.append(TaskRow(task, PAPER_BC_SUCCESS[task], counts))
    return rows


def _mean(values: list[float]) -> float:
    finite = [v for v in values if v == v]
    return sum(finite) / len(finite) if finite else float("nan")


def to_markdown(rows: Sequence[TaskRow]) -> str:
    """Columns: task, ``successes/N (rate)`` per policy label, the paper's rate; a mean row."""
    labels = list(rows[0].counts) if rows else []
    out = [
        "| task | " + " | ".join(f"{label} successes/N" for label in labels) + " | paper rate |",
        "|---|" + "---:|" * len(labels) + "---:|",
    ]
    for row in rows:
        cells = [f"{row.counts[label][0]}/{row.counts[label][1]} ({row.rate(label):.2f})" for label in labels]
        out.append(f"| {row.task} | " + " | ".join(cells) + f" | {row.paper:.2f} |")
    means = [f"{_mean([r.rate(label) for r in rows]):.3f}" for label in labels]
    out.append("| **mean** | " + " | ".join(means) + f" | {_mean([r.paper for r in rows]):.3f} |")
    return "\n".join(out) + "\n"


def to_csv(rows: Sequence[TaskRow]) -> str:
    """Columns: task, ``<label>_successes``, ``<label>_episodes``, ``<label>_rate`` per label, paper."""
    labels = list(rows[0].counts) if rows else []
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["task"] + [f"{x}_{k}" for x in labels for k in ("successes", "episodes", "rate")] + ["paper"])
    for row in rows:
        w.writerow(
            [row.task] + [v for label in labels for v in (*row.counts[label], round(row.rate(label), 4))] + [row.paper]
        )
    return buf.getvalue()


def plot_success(rows: Sequence[TaskRow], path: Path) -> Path:
    """Grouped bars: the paper's rate and each policy's measured rate, per task."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = ["paper", *(list(rows[0].counts) if rows else [])]
    x = np.arange(len(rows))
    width = 0.8 / max(len(labels), 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, label in enumerate(labels):
        values = [r.paper if label == "paper" else r.rate(label) for r in rows]
        ax.bar(x + (k - (len(labels) - 1) / 2) * width, values, width, label=label)
    ax.set_xticks(x, [r.task for r in rows])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title("behaviour cloning in simulation vs the paper")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def write_report(rows: Sequence[TaskRow], out_dir: Path, stem: str = "bc_success") -> list[Path]:
    """``<stem>.md``, ``<stem>.csv`` and ``<stem>.png`` in ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    md, table = out_dir / f"{stem}.md", out_dir / f"{stem}.csv"
    md.write_text(to_markdown(rows))
    table.write_text(to_csv(rows))
    return [md, table, plot_success(rows, out_dir / f"{stem}.png")]
