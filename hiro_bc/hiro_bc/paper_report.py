"""``paper_table``'s report: ``docs/results/bc.md`` and its plot from the run's state (pure files).

The table puts each variant's per-task success (lockstep, Wilson 95 % interval, counts) beside
the paper's rate and the baselines on the same seeds; below it the wall time of every stage,
the mode, N, the seeds, the schedule, and per task and variant the dataset fingerprint, the
checkpoint's sha256 and the samples it was trained on.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import os
from pathlib import Path
from typing import Any

from hiro_bc import paper_protocol as pp
from hiro_msgs_py.tasks import BC_TASKS

POLICY_LABEL = "policy"
"""The label ``closed_loop`` gives the checkpoints' column in its ``success.csv``."""


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()[:16]


def columns_of(state: dict[str, Any], variants: list[str]) -> dict[str, dict[str, tuple[int, int]]]:
    """Column name -> task -> (successes, N): the variants' policy column, then each baseline."""
    evals = state.get("evaluations", {})
    columns: dict[str, dict[str, tuple[int, int]]] = {}
    for name in variants:
        if name in evals and Path(evals[name]).is_file():
            table = pp.read_success_csv(Path(evals[name]))
            columns[name] = {
                t: counts.get(POLICY_LABEL, next(iter(counts.values()))) for t, counts in table.items() if counts
            }
    if "baselines" in evals and Path(evals["baselines"]).is_file():
        for task, counts in pp.read_success_csv(Path(evals["baselines"])).items():
            for label, c in counts.items():
                columns.setdefault(label, {})[task] = c
    return columns


def write_report(
    state: dict[str, Any], args: argparse.Namespace, schedule: pp.Schedule, variants: list[str], path: Path
) -> Path:
    tasks = list(args.tasks)
    columns = columns_of(state, variants)
    lines = [
        "# Behaviour cloning: the paper's table, reproduced",
        "",
        "Written by `ros2 run hiro_bc paper_table"
        + (" --quick" if args.quick else "")
        + "` (every stage cached: rerun to continue).",
        "",
        f"- Evaluation: **lockstep** (`hiro_sim closed_loop mode:=lockstep`), N = {args.episodes_per_task} "
        f"held-out episodes per task, `seed:={args.seed}` (episode seeds `seed * 10000 + 100 * task + episode + 1`; "
        "the demonstrations' seeds are below 1000).",
        f"- Machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} when this report was written "
        "(lockstep outcomes do not depend on it; wall times do).",
        f"- Training: one model per task, {args.samples_per_task} samples per task asked (the paper: ~600), "
        f"{schedule.epochs} epochs x {schedule.steps_per_epoch} steps, batch {schedule.batch_size}, Adam 1e-3"
        + (" (reduced: `--quick`)" if args.quick else " (the paper's schedule)")
        + f", device {args.device}.",
        *(
            [
                f"- Simulator: `{state['simulator']}` (`paper_protocol.simulator_fingerprint`: hiro_sim's sources "
                "and models, part of every evaluation's cache key)."
            ]
            if "simulator" in state
            else []
        ),
        "- Cells: success rate [Wilson 95 % interval] (successes/N); `-`: not evaluated.",
        *(
            [f"- Not in this table (not run with these settings): {', '.join(missing)}."]
            if (missing := [t for t in BC_TASKS if t not in tasks])
            else []
        ),
        "",
    ]
    if columns:
        lines += [pp.results_table(tasks, columns), ""]
        pp.plot_results(tasks, columns, path.with_suffix(".png"))
        lines += [f"![success rates]({path.with_suffix('.png').name})", ""]
    else:
        lines += ["No evaluation has finished yet (run the `evaluate` stage).", ""]
    lines += [
        "## Wall time",
        "",
        "Per stage, summed over the completed runs of this work folder (a stage interrupted and",
        "rerun from its cache counts only the finishing run):",
        "",
        "| stage | wall s |",
        "|---|---:|",
    ]
    for stage, seconds in state.get("wall_s", {}).items():
        lines.append(f"| {stage} | {seconds:.0f} |")
    lines += ["", "Per evaluation, the sum of `closed_loop`'s per-episode wall seconds:", ""]
    lines += ["| evaluation | episodes | wall s |", "|---|---:|---:|"]
    for name, csv_path in state.get("evaluations", {}).items():
        episodes = Path(csv_path).with_name("episodes.csv")
        if episodes.is_file():
            with open(episodes, newline="") as fh:
                walls = [float(r["wall_s"]) for r in csv.DictReader(fh)]
            lines.append(f"| {name} | {len(walls)} | {sum(walls):.0f} |")
    lines += [
        "",
        "## Models",
        "",
        "| task | variant | frames | episodes | train s | dataset fingerprint | checkpoint sha256 |",
        "|---|---|---:|---:|---:|---|---|",
    ]
    for name, per_task in state.get("models", {}).items():
        for task, m in per_task.items():
            if task not in tasks:
                continue
            ckpt = Path(m["checkpoint"])
            sha = file_sha256(ckpt) if ckpt.is_file() else "missing"
            lines.append(
                f"| {task} | {name} | {m['frames']} | {m['episodes']} | {m.get('train_s', float('nan')):.0f} "
                f"| `{m['dataset_fingerprint']}` | `{sha}` |"
            )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
