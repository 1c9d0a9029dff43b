"""The paper's behaviour-cloning protocol as data (pure): variants, schedules, which
demonstrations train a task's model, and the results table of ``paper_table``.

The paper trains one model per task on about 600 samples of that task (camera frames of
successful demonstrations), 45 epochs x 45 steps, batch 75, Adam; the authors' code regresses
with MSE, PilotNet-like (``model.ModelConfig``).  ``Variant`` names a model of the table:
action mode (binary, the paper's; ternary, beyond it), architecture and loss.
"""

from __future__ import annotations

import csv
import hashlib
import importlib.util
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from hiro_bc.labels import ACTION_MODES, ActionMode, LabelRule
from hiro_bc.metrics import wilson_interval
from hiro_bc.model import Arch, Loss, ModelConfig
from hiro_msgs_py.tasks import PAPER_BC_SUCCESS

PAPER_SAMPLES_PER_TASK = 600
"""The paper: "Throughout each task, we process approximately 600 data samples"."""
DEMO_SEED_BASE = 0
"""The wearer's ``seed`` of recording round k is ``DEMO_SEED_BASE + 100 k`` (episode seeds
below 1000)."""
EVAL_SEED_BASE = 1001
"""``closed_loop``'s ``seed``: it plays episode seeds ``seed * 10000 + 100 * task + episode + 1``
(>= 10,010,001), never a demonstration's: the evaluation is held out."""
BASELINES: tuple[str, ...] = ("never_step", "replay", "wearer")


@dataclass(frozen=True)
class Schedule:
    epochs: int
    steps_per_epoch: int
    batch_size: int

    @property
    def samples(self) -> int:
        return self.epochs * self.steps_per_epoch * self.batch_size


PAPER_SCHEDULE = Schedule(45, 45, 75)
QUICK_SCHEDULE = Schedule(4, 10, 16)
"""``--quick`` (and ``make demo``): a reduced schedule (640 samples a model, ~0.5 % of the paper's)."""


@dataclass(frozen=True)
class Variant:
    """One column of the table: a model per task of this action mode, architecture and loss."""

    action: ActionMode = "binary"
    arch: Arch = "pilotnet"
    loss: Loss = "bce"

    @property
    def name(self) -> str:
        return f"{self.action}-{self.arch}-{self.loss}"

    def model_config(self) -> ModelConfig:
        return ModelConfig(arch=self.arch, loss=self.loss, action=self.action)

    def label_rule(self) -> LabelRule:
        return LabelRule(action=self.action)

    @classmethod
    def parse(cls, text: str) -> Variant:
        """``action[-arch[-loss]]``, e.g. ``binary``, ``ternary-pilotnet-bce``, ``binary-paper-mse``."""
        parts = text.split("-")
        if not 1 <= len(parts) <= 3 or parts[0] not in ACTION_MODES:
            raise ValueError(f"variant {text!r}: expected action[-arch[-loss]] with action in {ACTION_MODES}")
        defaults = cls()
        arch = parts[1] if len(parts) > 1 else defaults.arch
        loss = parts[2] if len(parts) > 2 else defaults.loss
        if arch not in ("pilotnet", "paper") or loss not in ("bce", "mse"):
            raise ValueError(f"variant {text!r}: arch must be pilotnet|paper, loss bce|mse")
        return cls(parts[0], arch, loss)  # type: ignore[arg-type]


def simulator_fingerprint() -> str:
    """16 hex digits of SHA-256 over the installed ``hiro_sim``'s Python sources and model
    files (``share/hiro_sim/models``): what a demonstration or an evaluation depends on besides
    its own parameters (the tasks' objects, placements, synergies and detectors, the scenes).
    Found by path, without importing ``hiro_sim``; "unknown" when neither is found."""
    files: list[tuple[str, Path]] = []
    spec = importlib.util.find_spec("hiro_sim")
    for root in (spec.submodule_search_locations or []) if spec is not None else []:
        files += [(f"py/{f.relative_to(root)}", f) for f in sorted(Path(root).rglob("*.py"))]
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            models = Path(get_package_share_directory("hiro_sim")) / "models"
            files += [(f"models/{f.relative_to(models)}", f) for f in sorted(models.rglob("*.xml"))]
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    if not files:
        return "unknown"
    digest = hashlib.sha256()
    for name, path in files:
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def pick_episodes(frames: Sequence[tuple[str, int]], target: int) -> list[str]:
    """Episode keys, in the given order, until their frames reach ``target`` (all if fewer)."""
    chosen, total = [], 0
    for key, n in frames:
        if total >= target:
            break
        chosen.append(key)
        total += n
    return chosen


def read_success_csv(path: Path) -> dict[str, dict[str, tuple[int, int]]]:
    """``closed_loop``'s ``success.csv``: task -> label -> (successes, episodes), from its
    ``<label>_successes`` / ``<label>_episodes`` columns."""
    out: dict[str, dict[str, tuple[int, int]]] = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            labels = [c[: -len("_successes")] for c in row if c.endswith("_successes")]
            out[row["task"]] = {lab: (int(row[f"{lab}_successes"]), int(row[f"{lab}_episodes"])) for lab in labels}
    return out


def cell(counts: tuple[int, int] | None) -> str:
    """``0.70 [0.48, 0.85] (14/20)``, or ``-`` when not evaluated."""
    if counts is None or counts[1] == 0:
        return "-"
    k, n = counts
    lo, hi = wilson_interval(k, n)
    return f"{k / n:.2f} [{lo:.2f}, {hi:.2f}] ({k}/{n})"


def mean_rate(rows: Sequence[tuple[int, int] | None]) -> str:
    rates = [k / n for c in rows if c is not None for k, n in [c] if n]
    return f"{sum(rates) / len(rates):.3f}" if rates else "-"


def results_table(tasks: Sequence[str], columns: dict[str, dict[str, tuple[int, int]]]) -> str:
    """Markdown: one row per task, the paper's rate, then each column (variant or baseline:
    task -> (successes, N)) as rate, Wilson 95 % interval and counts; a mean row."""
    names = list(columns)
    lines = ["| task | paper | " + " | ".join(names) + " |", "|---|---:|" + "---:|" * len(names)]
    for task in tasks:
        cells = [cell(columns[c].get(task)) for c in names]
        lines.append(f"| {task} | {PAPER_BC_SUCCESS[task]:.2f} | " + " | ".join(cells) + " |")
    paper_mean = sum(PAPER_BC_SUCCESS[t] for t in tasks) / len(tasks)
    means = [mean_rate([columns[c].get(t) for t in tasks]) for c in names]
    lines.append(f"| **mean** | {paper_mean:.3f} | " + " | ".join(means) + " |")
    return "\n".join(lines) + "\n"


def plot_results(tasks: Sequence[str], columns: dict[str, dict[str, tuple[int, int]]], path: Path) -> Path:
    """Grouped bars per task (paper, then each column) with Wilson 95 % error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = ["paper", *columns]
    width = 0.8 / len(names)
    fig, ax = plt.subplots(figsize=(max(7.0, 1.6 * len(tasks)), 4))
    x = np.arange(len(tasks))
    for i, name in enumerate(names):
        if name == "paper":
            rates = [PAPER_BC_SUCCESS[t] for t in tasks]
            err = None
        else:
            counts = [columns[name].get(t, (0, 0)) for t in tasks]
            rates = [k / n if n else np.nan for k, n in counts]
            bounds = [wilson_interval(k, n) if n else (np.nan, np.nan) for k, n in counts]
            err = np.array([[r - lo, hi - r] for r, (lo, hi) in zip(rates, bounds, strict=True)]).T
        ax.bar(x + (i - (len(names) - 1) / 2) * width, rates, width, label=name, yerr=err, capsize=2)
    ax.set_xticks(x, list(tasks))
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plain(obj: Any) -> Any:
    """A dataclass as JSON-able data."""
    return asdict(obj)
