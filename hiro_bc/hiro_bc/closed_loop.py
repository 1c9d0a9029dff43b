"""Closed-loop evaluation in simulation: the episode loop's specification and the results table.

Pure: no ROS, no simulator.  The simulator side plugs in through one hook, an
``EpisodeRunner``: a callable that takes an ``EpisodeSpec`` and plays that episode, then
returns an ``EpisodeResult``.  For each paper task the runner is expected to

1. select the task in the simulator (``select_task``) and reset it with ``spec.seed``;
2. put the rail at ``spec.approach_height_m`` (100 mm) above the object, hand open;
3. start the policy under test (``spec.policy``: a checkpoint driving ``hiro_bc policy``,
   or the ``never_step`` baseline that publishes nothing) and let it drive the hand from the
   camera at ``spec.camera_rate_hz``, while the rail descends at ``spec.descent_speed_m_s``
   until contact or the bottom of travel, as in the paper;
4. after ``spec.hold_s`` (the lift/hold phase), ask the simulator's success detector
   (``task_status``) and return success, or failure when ``spec.max_duration_s`` passes.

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

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M, BC_TASKS, CAMERA_RATE_HZ, PAPER_BC_SUCCESS

NEVER_STEP = "never_step"
"""The baseline policy: publishes no step, so the hand never closes."""


@dataclass(frozen=True)
class EpisodeSpec:
    task: str
    episode: int
    seed: int
    policy: str  # a checkpoint path, or NEVER_STEP
    approach_height_m: float = APPROACH_HEIGHT_M
    descent_speed_m_s: float = 0.02
    camera_rate_hz: float = CAMERA_RATE_HZ
    hold_s: float = 2.0
    max_duration_s: float = 20.0

    def __post_init__(self) -> None:
        if self.task not in PAPER_BC_SUCCESS:
            raise ValueError(f"unknown task {self.task!r}; expected one of {BC_TASKS}")
        if not 0.0 < self.approach_height_m <= 0.45:
            raise ValueError(f"approach_height_m must be in (0, 0.45] m, got {self.approach_height_m}")
        if not self.descent_speed_m_s > 0 or not self.camera_rate_hz > 0:
            raise ValueError("descent_speed_m_s and camera_rate_hz must be > 0, got "
                             f"{self.descent_speed_m_s}, {self.camera_rate_hz}")
        if not self.max_duration_s > self.hold_s >= 0:
            raise ValueError(f"need max_duration_s > hold_s >= 0, got {self.max_duration_s}, {self.hold_s}")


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
    policies: dict[str, str], tasks: Sequence[str] = BC_TASKS, episodes_per_task: int = 10,
    seed: int = 0, **overrides: float,
) -> list[EpisodeSpec]:
    """Specs for every (policy label -> policy) x task x episode; episode e of a task uses the
    same seed for every policy, so policies are compared on the same scenes."""
    if episodes_per_task < 1:
        raise ValueError(f"episodes_per_task must be >= 1, got {episodes_per_task}")
    return [EpisodeSpec(task=t, episode=e, seed=seed * 10_000 + i * 100 + e, policy=p, **overrides)
            for p in policies.values() for i, t in enumerate(tasks)
            for e in range(episodes_per_task)]


def evaluate(specs: Sequence[EpisodeSpec], runner: EpisodeRunner,
             progress: Callable[[EpisodeResult], None] | None = None) -> list[EpisodeResult]:
    """Run every spec; a runner error counts as a failed episode with the error as its note."""
    results = []
    for spec in specs:
        try:
            result = runner(spec)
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
    labels = list(rows[0].counts) if rows else []
    out = ["| task | paper | " + " | ".join(labels) + " |",
           "|---|---:|" + "---:|" * len(labels)]
    for row in rows:
        cells = [f"{row.counts[label][0]}/{row.counts[label][1]} ({row.rate(label):.2f})"
                 for label in labels]
        out.append(f"| {row.task} | {row.paper:.2f} | " + " | ".join(cells) + " |")
    means = [f"{_mean([r.rate(label) for r in rows]):.3f}" for label in labels]
    out.append(f"| **mean** | {_mean([r.paper for r in rows]):.3f} | " + " | ".join(means) + " |")
    return "\n".join(out) + "\n"


def to_csv(rows: Sequence[TaskRow]) -> str:
    labels = list(rows[0].counts) if rows else []
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["task", "paper"] + [f"{x}_{k}" for x in labels for k in ("successes", "episodes", "rate")])
    for row in rows:
        w.writerow([row.task, row.paper] + [v for label in labels for v in
                                           (*row.counts[label], round(row.rate(label), 4))])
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
