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
    assert "| cup | 2/4 (0.50; 0.15-0.85) | 0/4 (0.00; 0.00-0.49) | 0.67 |" in md
    assert md.rstrip().endswith("| 0.754 |")  # the mean of the paper's five rates (its text says 0.722)
    table = list(csv.reader(io.StringIO(cl.to_csv(rows))))
    keys = ("successes", "episodes", "rate", "ci_low", "ci_high", "aborted")
    assert table[0] == ["task", *(f"{x}_{k}" for x in ("bc", "never_step") for k in keys), "paper", "mode"]
    assert table[2][:7] == ["cup", "2", "4", "0.5", "0.15", "0.85", "0"]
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

    with pytest.raises(cl.EvaluationAborted, match="gone") as stopped:
        cl.evaluate(specs, gone, mode="lockstep")
    assert isinstance(stopped.value, cl.EvaluationStopped)
    (aborted,) = stopped.value.results  # the first episode, recorded; the second never ran
    assert aborted.outcome == cl.ABORTED and not aborted.success and aborted.mode == "lockstep"
    assert "gone" in aborted.note
    row = cl.success_table(stopped.value.results)[0]
    assert row.counts == {"bc": (0, 0)} and row.aborted == {"bc": 1}  # not a failure
    assert "- (1 aborted)" in cl.to_markdown([row], "lockstep")


def test_one_checkpoint_per_task_and_the_baselines_share_the_seeds(tmp_path: Path) -> None:
    per_task = cl.parse_task_checkpoints(["cup=/r/cup.pt", " faucet = /r/faucet.pt ", ""])
    assert per_task == {"cup": "/r/cup.pt", "faucet": "/r/faucet.pt"}
    for bad, why in (["cup"], "task=path"), (["juggling=/x.pt"], "unknown task"), (["cup=/a", "cup=/b"], "twice"):
        with pytest.raises(ValueError, match=why):
            cl.parse_task_checkpoints(bad)
    labels = {"policy": per_task, cl.NEVER_STEP: cl.NEVER_STEP, cl.WEARER: cl.WEARER}
    specs = cl.episode_specs(labels, FakeRail, tasks=["cup", "faucet"], episodes_per_task=3, seed=2)
    assert {s.policy for s in specs if s.label == "policy" and s.task == "faucet"} == {"/r/faucet.pt"}
    assert {s.label for s in specs} == {"policy", "never_step", "wearer"}
    by_label = {label: [s.seed for s in specs if s.label == label] for label in labels}
    assert by_label["policy"] == by_label["never_step"] == by_label["wearer"]
    with pytest.raises(ValueError, match=r"no checkpoint for tasks \['wire_ball'\]"):
        cl.episode_specs({"policy": per_task}, FakeRail, tasks=["cup", "wire_ball"])
    results = [
        cl.EpisodeResult(s, s.episode == 0, 1.0, steps_published=7, missed_frames=0, mode="lockstep") for s in specs
    ]
    path = cl.write_episodes(results, tmp_path / "episodes.csv")
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    assert list(rows[0]) == list(cl.EPISODE_COLUMNS)
    assert rows[0]["outcome"] == "success" and rows[1]["outcome"] == "failure" and rows[0]["mode"] == "lockstep"
    assert rows[0]["steps"] == "7" and rows[0]["missed_frames"] == "0"
    md = cl.to_markdown(cl.success_table(results), "lockstep")
    assert md.startswith("Evaluation mode: **lockstep**")
    assert "| cup | 1/3 (0.33; 0.06-0.79) | 1/3 (0.33; 0.06-0.79) | 1/3 (0.33; 0.06-0.79) | 0.67 |" in md
    with pytest.raises(ValueError, match="does not fit"):
        cl.EpisodeResult(specs[0], True, 1.0, outcome=cl.ABORTED)


def test_wilson_interval_against_known_values() -> None:
    from hiro_bc.metrics import wilson_interval

    # Wilson (1927) score interval, z = 1.96: published values (e.g. Brown, Cai & DasGupta
    # 2001; any statistics package's binom "wilson" method), 4 decimals.
    for (k, n), (lo, hi) in {
        (0, 10): (0.0, 0.2775),
        (1, 10): (0.0179, 0.4042),
        (5, 10): (0.2366, 0.7634),
        (10, 10): (0.7225, 1.0),
        (0, 20): (0.0, 0.1611),
        (12, 20): (0.3866, 0.7812),
        (15, 20): (0.5313, 0.8881),
        (20, 20): (0.8389, 1.0),
    }.items():
        got = wilson_interval(k, n)
        assert got == pytest.approx((lo, hi), abs=1e-4), (k, n, got)
    assert wilson_interval(3, 4, z=1.0) == pytest.approx((0.5, 0.9), abs=1e-3)
    for bad in ((-1, 5), (6, 5), (0, 0), (1.5, 4)):
        with pytest.raises(ValueError):
            wilson_interval(*bad)  # type: ignore[arg-type]
