"""The closed-loop evaluation library with a scripted runner standing in for the simulator."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import pytest

from hiro_bc import closed_loop as cl
from hiro_msgs_py.tasks import BC_TASKS, PAPER_BC_SUCCESS


@dataclass(frozen=True)
class FakeRail:
    """A stand-in for hiro_sim.rail_profile.RailProfile (this test needs no simulator)."""

    task: str
    seed: int
    duration: float = 12.0
    start_height: float = 0.18

    def target(self, t: float) -> float:
        return self.start_height


def test_specs_take_the_rail_motion_from_the_rail_source() -> None:
    """The real source: hiro_sim.rail_profile (the profile the wearer's demonstrations follow)."""
    from hiro_sim import rail_profile

    specs = cl.episode_specs(
        {"bc": "x.pt"}, rail_profile.make_rail_profile, tasks=["cup"], episodes_per_task=2, seed=1001
    )
    for spec in specs:
        expected = rail_profile.make_rail_profile("cup", spec.seed)
        assert spec.rail == expected and spec.duration_s == pytest.approx(expected.duration)
        assert spec.rail.start_height == pytest.approx(expected.start_height)
    assert specs[0].seed != specs[1].seed


def scripted_runner(spec: cl.EpisodeSpec) -> cl.EpisodeResult:
    """bc succeeds on even episodes; never_step never does; faucet episode 1 crashes."""
    if spec.task == "faucet" and spec.episode == 1:
        raise RuntimeError("simulator died")
    success = spec.policy != cl.NEVER_STEP and spec.episode % 2 == 0
    return cl.EpisodeResult(spec, success, duration_s=5.0, steps_published=0 if spec.policy == cl.NEVER_STEP else 40)


def test_specs_table_and_outputs(tmp_path: Path) -> None:
    labels = {"bc": "/runs/cup/best.pt", "never_step": cl.NEVER_STEP}
    specs = cl.episode_specs(labels, FakeRail, episodes_per_task=4, seed=7)
    assert len(specs) == 2 * len(BC_TASKS) * 4
    # both policies see the same scenes
    assert [s.seed for s in specs if s.policy == cl.NEVER_STEP] == [s.seed for s in specs if s.policy == labels["bc"]]
    assert all(s.rail == FakeRail(s.task, s.seed) for s in specs)
    assert len({s.seed for s in specs}) == len(BC_TASKS) * 4 and min(s.seed for s in specs) > 0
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
    assert md.startswith("| task | bc successes/N | never_step successes/N | paper rate |")
    assert "| cup | 2/4 (0.50) | 0/4 (0.00) | 0.67 |" in md
    assert md.rstrip().endswith("| 0.754 |")  # the mean of the paper's five rates (its text says 0.722)
    table = list(csv.reader(io.StringIO(cl.to_csv(rows))))
    assert table[0] == [
        "task",
        "bc_successes",
        "bc_episodes",
        "bc_rate",
        "never_step_successes",
        "never_step_episodes",
        "never_step_rate",
        "paper",
    ]
    assert table[2][:4] == ["cup", "2", "4", "0.5"]
    png = cl.plot_success(rows, tmp_path / "success.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
    md_path, csv_path, png_path = cl.write_report(rows, tmp_path / "report")
    assert md_path.read_text() == md and png_path.stat().st_size > 1000


def test_spec_validation() -> None:
    rail = FakeRail("cup", 1)
    with pytest.raises(ValueError, match="'juggling'"):
        cl.EpisodeSpec(task="juggling", episode=0, seed=1, policy=cl.NEVER_STEP, rail=rail)
    with pytest.raises(ValueError, match="seed must be > 0"):
        cl.EpisodeSpec(task="cup", episode=0, seed=0, policy=cl.NEVER_STEP, rail=rail)
    with pytest.raises(ValueError, match="last > 0 s, got 0.0"):
        cl.EpisodeSpec(task="cup", episode=0, seed=1, policy=cl.NEVER_STEP, rail=FakeRail("cup", 1, duration=0.0))
    with pytest.raises(ValueError, match="'juggling'"):
        cl.episode_specs({"bc": "x.pt"}, FakeRail, tasks=["juggling"])


def test_an_aborted_run_is_not_scored_as_failures() -> None:
    specs = cl.episode_specs({"bc": "x.pt"}, FakeRail, tasks=["cup"], episodes_per_task=2)

    def gone(spec: cl.EpisodeSpec) -> cl.EpisodeResult:
        raise cl.EvaluationAborted("the simulator is gone")

    with pytest.raises(cl.EvaluationAborted, match="gone"):
        cl.evaluate(specs, gone)
