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
(``hiro_msgs_py.tasks.PAPER_BC_SUCCESS``) with Wilson 95 % intervals
(``hiro_bc.metrics.wilson_interval``), and ``to_markdown``/``to_csv``/``plot_success`` (or
``write_report``, all three) write the table and a bar plot; ``write_episodes`` one row per
episode.  Every table says which evaluation ``mode`` produced it: ``lockstep`` (the simulator
waits at each camera frame for its answer: deterministic, ``hiro_sim.lockstep``) or
``realtime`` (the realism check: the policy must keep up with the camera).

Labels: ``policy`` (the checkpoint under test, one per task) and the baselines on the same
seeds: ``never_step`` (publishes no step: the hand never closes), ``replay`` (the nearest
demonstration's joint trajectory played open-loop through the PID: the paper's method 1) and
``wearer`` (the scripted virtual wearer that recorded the demonstrations: the ceiling).

An episode's ``outcome`` is ``success``, ``failure`` or ``aborted`` (the simulator stopped
under it: not the policy's failure, left out of N; the run stops there).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from hiro_bc.metrics import wilson_interval
from hiro_msgs_py.tasks import BC_TASKS, CAMERA_RATE_HZ, PAPER_BC_SUCCESS

NEVER_STEP = "never_step"
"""The baseline policy: publishes no step, so the hand never closes."""
REPLAY = "replay"
"""The baseline that replays the nearest demonstration open-loop through the PID."""
WEARER = "wearer"
"""The baseline that is the scripted wearer itself (the ceiling)."""
BASELINES = (NEVER_STEP, REPLAY, WEARER)
POLICY_LABEL = "policy"
MODES = ("lockstep", "realtime")
"""Evaluation modes (see the module docstring)."""
SUCCESS, FAILURE, ABORTED = "success", "failure", "aborted"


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
    records the episode as ABORTED instead of scoring a failure, and stops."""


class EvaluationStopped(EvaluationAborted):
    """Raised by ``evaluate`` after an abort: ``results`` holds every episode run so far,
    the aborted one last."""

    def __init__(self, reason: str, results: list[EpisodeResult]) -> None:
        super().__init__(reason)
        self.results = results


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: ``task`` (a paper task), ``episode`` (0-based within the task), ``seed``
    (object pose and rail variation; the same for every policy), ``policy`` (a checkpoint path
    or NEVER_STEP), ``rail`` (the rail motion, from ``hiro_sim.rail_profile``) and the camera
    rate the policy runs at, Hz."""

    task: str
    episode: int
    seed: int
    policy: str  # a checkpoint path, or one of BASELINES
    rail: RailMotion
    camera_rate_hz: float = CAMERA_RATE_HZ
    label: str = ""  # the table's column; default: the baseline's name, else POLICY_LABEL

    def __post_init__(self) -> None:
        if self.task not in PAPER_BC_SUCCESS:
            raise ValueError(f"unknown task {self.task!r}; expected one of {BC_TASKS}")
        if not self.seed > 0:
            raise ValueError(f"seed must be > 0 (0 makes the simulator draw one), got {self.seed}")
        if not self.policy:
            raise ValueError(f"policy must be a checkpoint path or one of {BASELINES}, got ''")
        if not self.label:
            object.__setattr__(self, "label", self.policy if self.policy in BASELINES else POLICY_LABEL)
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
    """``steps_published``: joint steps of the episode; ``missed_frames``: camera frames the
    lockstep simulator stopped waiting for; ``outcome``: SUCCESS, FAILURE or ABORTED (default
    from ``success``); ``mode``: the evaluation mode."""

    spec: EpisodeSpec
    success: bool
    duration_s: float
    steps_published: int = 0
    note: str = ""
    missed_frames: int = 0
    outcome: str = ""
    mode: str = ""

    def __post_init__(self) -> None:
        if not self.outcome:
            object.__setattr__(self, "outcome", SUCCESS if self.success else FAILURE)
        if self.outcome not in (SUCCESS, FAILURE, ABORTED) or (self.outcome == SUCCESS) != self.success:
            raise ValueError(f"outcome {self.outcome!r} does not fit success={self.success}")


EpisodeRunner = Callable[[EpisodeSpec], EpisodeResult]
"""The simulator hook (see the module docstring)."""


def episode_specs(
    policies: Mapping[str, str | Mapping[str, str]],
    rail: RailSource,
    tasks: Sequence[str] = BC_TASKS,
    episodes_per_task: int = 10,
    seed: int = 1,
    camera_rate_hz: float = CAMERA_RATE_HZ,
) -> list[EpisodeSpec]:
    """Specs for every (label -> policy) x task x episode, label by label.  A policy is a
    checkpoint path or a baseline for every task, or a ``{task: checkpoint}`` mapping (one
    model per task).  Episode e of task number i gets seed ``seed * 10000 + 100 * i + e + 1``
    (uint32) for every label, so all are compared on the same scenes and the same rail
    motion ``rail(task, seed)``."""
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
    for label, p in policies.items():
        missing = [t for t in tasks if not isinstance(p, str) and t not in p]
        if missing:
            raise ValueError(f"{label}: no checkpoint for tasks {missing}")
    motions = {key: rail(key[0], s) for key, s in seeds.items()}
    return [
        EpisodeSpec(
            task=t,
            episode=e,
            seed=seeds[t, e],
            policy=p if isinstance(p, str) else p[t],
            rail=motions[t, e],
            camera_rate_hz=camera_rate_hz,
            label=label,
        )
        for label, p in policies.items()
        for t in tasks
        for e in range(episodes_per_task)
    ]


def parse_task_checkpoints(entries: Sequence[str]) -> dict[str, str]:
    """``["task=path", ...]`` -> ``{task: path}``; ValueError for a malformed entry, an
    unknown or repeated task.  Blank entries are skipped (a ROS string-array parameter
    cannot default to an empty list, so its default is ``[""]``)."""
    out: dict[str, str] = {}
    for entry in entries:
        if not entry.strip():
            continue
        task, sep, path = (x.strip() for x in entry.partition("="))
        if not sep or not task or not path:
            raise ValueError(f"task_checkpoints entries must be 'task=path', got {entry!r}")
        if task not in PAPER_BC_SUCCESS:
            raise ValueError(f"task_checkpoints: unknown task {task!r}; expected one of {list(BC_TASKS)}")
        if task in out:
            raise ValueError(f"task_checkpoints: task {task!r} given twice")
        out[task] = path
    return out


def evaluate(
    specs: Sequence[EpisodeSpec],
    runner: EpisodeRunner,
    progress: Callable[[EpisodeResult], None] | None = None,
    mode: str = "",
) -> list[EpisodeResult]:
    """Run every spec; a runner error counts as a failed episode with the error as its note.
    ``EvaluationAborted`` stops the run: that episode is recorded as ABORTED (with the
    reason as its note), the later ones are not run, and ``EvaluationStopped`` carries the
    results so far."""
    results: list[EpisodeResult] = []
    for spec in specs:
        try:
            result = runner(spec)
        except EvaluationAborted as err:
            results.append(EpisodeResult(spec, False, 0.0, note=f"aborted: {err}", outcome=ABORTED, mode=mode))
            if progress is not None:
                progress(results[-1])
            raise EvaluationStopped(str(err), results) from err
        except Exception as err:  # one broken episode must not lose the others' results
            result = EpisodeResult(spec, False, 0.0, note=f"error: {type(err).__name__}: {err}", mode=mode)
        results.append(result)
        if progress is not None:
            progress(result)
    return results


@dataclass(frozen=True)
class TaskRow:
    """One task: ``counts`` label -> (successes, episodes scored), ``aborted`` label -> count
    (not in the episodes), the paper's rate."""

    task: str
    paper: float
    counts: dict[str, tuple[int, int]]
    aborted: dict[str, int] = field(default_factory=dict)

    def rate(self, label: str) -> float:
        s, n = self.counts.get(label, (0, 0))
        return s / n if n else float("nan")

    def interval(self, label: str) -> tuple[float, float]:
        """Wilson 95 % interval of ``label``'s rate (NaN, NaN without an episode)."""
        s, n = self.counts.get(label, (0, 0))
        return wilson_interval(s, n) if n else (float("nan"), float("nan"))


def labels_of(results: Sequence[EpisodeResult]) -> list[str]:
    """The labels of ``results`` in order of first appearance."""
    return list(dict.fromkeys(r.spec.label for r in results))


def success_table(results: Sequence[EpisodeResult], labels: Sequence[str] | None = None) -> list[TaskRow]:
    """One row per task (paper order) with successes/episodes per label (aborted episodes
    are counted apart, not as failures)."""
    labels = list(labels) if labels is not None else labels_of(results)
    tasks = [t for t in BC_TASKS if any(r.spec.task == t for r in results)]
    rows = []
    for task in tasks:
        counts: dict[str, tuple[int, int]] = {label: (0, 0) for label in labels}
        aborted: dict[str, int] = {label: 0 for label in labels}
        for r in results:
            if r.spec.task != task or r.spec.label not in counts:
                continue
            if r.outcome == ABORTED:
                aborted[r.spec.label] += 1
                continue
            s, n = counts[r.spec.label]
            counts[r.spec.label] = (s + int(r.success), n + 1)
        rows.append(TaskRow(task, PAPER_BC_SUCCESS[task], counts, aborted))
    return rows


def _mean(values: list[float]) -> float:
    finite = [v for v in values if v == v]
    return sum(finite) / len(finite) if finite else float("nan")


def _cell(row: TaskRow, label: str) -> str:
    s, n = row.counts[label]
    if not n:
        return "-" + (f" ({row.aborted[label]} aborted)" if row.aborted.get(label) else "")
    lo, hi = row.interval(label)
    extra = f", {row.aborted[label]} aborted" if row.aborted.get(label) else ""
    return f"{s}/{n} ({row.rate(label):.2f}; {lo:.2f}-{hi:.2f}{extra})"


def to_markdown(rows: Sequence[TaskRow], mode: str = "") -> str:
    """A line naming the mode, then columns: task, ``successes/N (rate; Wilson 95 % interval)``
    per label, the paper's rate; a mean row."""
    labels = list(rows[0].counts) if rows else []
    head = [f"Evaluation mode: **{mode}**. Cells: successes/N (rate; Wilson 95 % interval).", ""] if mode else []
    out = [
        *head,
        "| task | " + " | ".join(f"{label} successes/N" for label in labels) + " | paper rate |",
        "|---|" + "---:|" * len(labels) + "---:|",
    ]
    for row in rows:
        cells = [_cell(row, label) for label in labels]
        out.append(f"| {row.task} | " + " | ".join(cells) + f" | {row.paper:.2f} |")
    means = [_mean([r.rate(label) for r in rows]) for label in labels]
    cells = [f"{m:.3f}" if m == m else "-" for m in means]
    out.append("| **mean** | " + " | ".join(cells) + f" | {_mean([r.paper for r in rows]):.3f} |")
    return "\n".join(out) + "\n"


def to_csv(rows: Sequence[TaskRow], mode: str = "") -> str:
    """Columns: task, per label ``<label>_successes``, ``_episodes``, ``_rate``, ``_ci_low``,
    ``_ci_high`` (Wilson 95 %), ``_aborted``; then paper, mode."""
    labels = list(rows[0].counts) if rows else []
    keys = ("successes", "episodes", "rate", "ci_low", "ci_high", "aborted")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["task"] + [f"{x}_{k}" for x in labels for k in keys] + ["paper", "mode"])
    for row in rows:
        cells: list[object] = [row.task]
        for label in labels:
            lo, hi = row.interval(label)
            cells += [*row.counts[label], round(row.rate(label), 4), round(lo, 4), round(hi, 4)]
            cells.append(row.aborted.get(label, 0))
        w.writerow([*cells, row.paper, mode])
    return buf.getvalue()


EPISODE_COLUMNS = (
    "task",
    "seed",
    "label",
    "outcome",
    "steps",
    "missed_frames",
    "mode",
    "episode",
    "success",
    "wall_s",
    "policy",
    "note",
)
"""``episodes.csv``'s columns (``write_episodes``)."""


def write_episodes(results: Sequence[EpisodeResult], path: Path) -> Path:
    """One row per episode (``EPISODE_COLUMNS``): task, seed, label, outcome, joint steps,
    missed frames, mode, episode index, success 0/1, wall seconds, policy, note."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(EPISODE_COLUMNS)
        for r in results:
            s = r.spec
            w.writerow(
                [
                    s.task,
                    s.seed,
                    s.label,
                    r.outcome,
                    r.steps_published,
                    r.missed_frames,
                    r.mode,
                    s.episode,
                    int(r.success),
                    round(r.duration_s, 2),
                    s.policy,
                    r.note,
                ]
            )
    return Path(path)


def plot_success(rows: Sequence[TaskRow], path: Path, mode: str = "") -> Path:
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
    ax.set_title("behaviour cloning in simulation vs the paper" + (f" ({mode})" if mode else ""))
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def write_report(rows: Sequence[TaskRow], out_dir: Path, stem: str = "bc_success", mode: str = "") -> list[Path]:
    """``<stem>.md``, ``<stem>.csv`` and ``<stem>.png`` in ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    md, table = out_dir / f"{stem}.md", out_dir / f"{stem}.csv"
    md.write_text(to_markdown(rows, mode))
    table.write_text(to_csv(rows, mode))
    return [md, table, plot_success(rows, out_dir / f"{stem}.png", mode)]
