"""paper_protocol (pure): variants, the ~600-sample choice of demonstrations, the table with
Wilson intervals read from closed_loop's success.csv, and the report from a run's state."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from hiro_bc import paper_protocol as pp
from hiro_bc.paper_report import write_report


def test_variants_parse_and_build_matching_configs() -> None:
    v = pp.Variant.parse("ternary-paper-mse")
    assert (v.action, v.arch, v.loss, v.name) == ("ternary", "paper", "mse", "ternary-paper-mse")
    assert v.model_config().action == v.label_rule().action == "ternary"
    assert pp.Variant.parse("binary") == pp.Variant("binary", "pilotnet", "bce")
    for bad in ("quaternary", "binary-resnet", "binary-paper-l1", "a-b-c-d"):
        with pytest.raises(ValueError, match="variant"):
            pp.Variant.parse(bad)
    assert pp.PAPER_SCHEDULE.samples == 45 * 45 * 75


def test_demonstrations_are_taken_until_the_samples_are_reached() -> None:
    frames = [("a", 300), ("b", 290), ("c", 310), ("d", 305)]
    assert pp.pick_episodes(frames, 600) == ["a", "b", "c"]  # 590 < 600 after two
    assert pp.pick_episodes(frames, 10_000) == ["a", "b", "c", "d"]
    assert pp.pick_episodes([], 600) == []


def test_table_and_report_from_success_csv(tmp_path: Path) -> None:
    csv = tmp_path / "success.csv"
    csv.write_text(
        "task,policy_successes,policy_episodes,policy_rate,policy_ci_low,policy_ci_high,policy_aborted,paper,mode\n"
        "cup,14,20,0.7,0.4810,0.8545,0,0.67,lockstep\n"
    )
    base = tmp_path / "base.csv"
    base.write_text(
        "task,never_step_successes,never_step_episodes,never_step_rate,paper,mode\ncup,0,20,0.0,0.67,lockstep\n"
    )
    assert pp.read_success_csv(csv) == {"cup": {"policy": (14, 20)}}
    assert pp.cell((14, 20)) == "0.70 [0.48, 0.85] (14/20)"
    assert pp.cell(None) == "-"
    state = {
        "wall_s": {"record": 752.0, "train": 120.0},
        "evaluations": {"binary-pilotnet-bce": str(csv), "baselines": str(base)},
        "models": {
            "binary-pilotnet-bce": {
                t: {"checkpoint": str(tmp_path / f"{t}.pt"), "frames": 600, "episodes": 2, "dataset_fingerprint": t}
                for t in ("cup", "faucet")
            }
        },
    }
    args = argparse.Namespace(
        tasks=["cup"], quick=True, episodes_per_task=20, seed=1001, samples_per_task=600, device="cpu"
    )
    out = write_report(state, args, pp.QUICK_SCHEDULE, ["binary-pilotnet-bce"], tmp_path / "bc.md")
    text = out.read_text()
    assert "| cup | 0.67 | 0.70 [0.48, 0.85] (14/20) | 0.00 [0.00, 0.16] (0/20) |" in text
    assert "**lockstep**" in text and "N = 20" in text and "| record | 752 |" in text
    assert (tmp_path / "bc.png").read_bytes()[:4] == b"\x89PNG"
    assert "| cup | binary-pilotnet-bce | 600 | 2 |" in text and "| faucet |" not in text  # only the table's tasks


def test_paper_table_refuses_a_bad_variant_with_the_reason(tmp_path: Path, capsys) -> None:
    from hiro_bc import paper_table

    assert paper_table.main(["--out", str(tmp_path), "--variants", "binary", "sideways"]) == 1
    assert "variant 'sideways'" in capsys.readouterr().err


def test_paper_table_n_given_wins_over_quick() -> None:
    from hiro_bc.paper_table import PAPER_N, QUICK_N, parse_args

    assert parse_args([]).episodes_per_task == PAPER_N == 20
    assert parse_args(["--quick"]).episodes_per_task == QUICK_N
    assert parse_args(["--quick", "--episodes-per-task", "20"]).episodes_per_task == 20
    assert parse_args(["--episodes-per-task", "5"]).episodes_per_task == 5


def test_simulator_fingerprint_follows_the_installed_simulator(tmp_path: Path, monkeypatch) -> None:
    """Stable while nothing changes; another model file (a moved object) gives another one."""
    import shutil

    from ament_index_python.packages import get_package_share_directory

    first = pp.simulator_fingerprint()
    assert first == pp.simulator_fingerprint() and len(first) == 16 and first != "unknown"
    share = tmp_path / "share" / "hiro_sim"
    shutil.copytree(Path(get_package_share_directory("hiro_sim")) / "models", share / "models")
    monkeypatch.setattr("ament_index_python.packages.get_package_share_directory", lambda _: str(share))
    assert pp.simulator_fingerprint() == first
    scene = share / "models" / "hiro_hand" / "scene_foam_rotate.xml"
    scene.write_text(scene.read_text().replace('<body name="foam" pos="', '<body name="foam" pos="0.001 '))
    assert pp.simulator_fingerprint() != first
