"""The closed-loop evaluation library with a scripted runner standing in for the simulator."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest
from hiro_msgs_py.tasks import BC_TASKS, PAPER_BC_SUCCESS

from hiro_bc import closed_loop as cl


def scripted_runner(spec: cl.EpisodeSpec) -> cl.EpisodeResult:
    """bc succeeds on even episodes; never_step never does; faucet episode 1 crashes."""
    if spec.task == "faucet" and spec.episode == 1:
        raise RuntimeError("simulator died")
    success = spec.policy != cl.NEVER_STEP and spec.episode % 2 == 0
    return cl.EpisodeResult(spec, success, duration_s=5.0, steps_published=0 if spec.policy == cl.NEVER_STEP else 40)


def test_specs_table_and_outputs(tmp_path: Path) -> None:
    labels = {"bc": "/runs/cup/best.pt", "never_step": cl.NEVER_STEP}
    specs = cl.episode_specs(labels, episodes_per_task=4, seed=7)
    assert len(specs) == 2 * len(BC_TASKS) * 4
    # both policies see the same scenes
    assert [s.seed for s in specs if s.policy == cl.NEVER_STEP] == \
        [s.seed for s in specs if s.policy == labels["bc"]]
    assert specs[0].approach_height_m == pytest.approx(0.100)
    seen = []
    results = cl.evaluate(specs, scripted_runner, progress=seen.append)
    assert len(seen) == len(specs)
    crashed = [r for r in results if r.note.startswith("error")]
    assert len(crashed) == 2 and "simulator died" in crashed[0].note and not crashed[0].success
    rows = cl.success_table(results, labels)
    assert [r.task for r in rows] == list(BC_TASKS)
    cup = next(r for r in rows if r.task == "cup")
    assert cup.counts == {"bc": (2, 4), "never_step": (0, 4)} and cup.paper == PAPER_BC_SUCCESS["cup"]
    md = cl.to_markdown(rows)
    assert "| cup | 0.67 | 2/4 (0.50) | 0/4 (0.00) |" in md
    assert "| **mean** | 0.754 |" in md  # the mean of the paper's five rates (its text says 0.722)
    table = list(csv.reader(io.StringIO(cl.to_csv(rows))))
    assert table[0][:5] == ["task", "paper", "bc_successes", "bc_episodes", "bc_rate"]
    png = cl.plot_success(rows, tmp_path / "success.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
    md_path, csv_path, png_path = cl.write_report(rows, tmp_path / "report")
    assert md_path.read_text() == md and png_path.stat().st_size > 1000


def test_spec_validation() -> None:
    with pytest.raises(ValueError, match="'juggling'"):
        cl.EpisodeSpec(task="juggling", episode=0, seed=0, policy=cl.NEVER_STEP)
    with pytest.raises(ValueError, match="approach_height_m"):
        cl.EpisodeSpec(task="cup", episode=0, seed=0, policy=cl.NEVER_STEP, approach_height_m=2.0)
