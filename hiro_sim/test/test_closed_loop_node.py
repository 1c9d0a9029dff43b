"""The installed ``closed_loop`` executable: refusals, and one cup episode against the real sim."""

from __future__ import annotations

import csv
import io
import subprocess
from pathlib import Path

import pytest
import torch

from hiro_bc.checkpoint import make_meta, save_checkpoint
from hiro_bc.labels import LabelRule
from hiro_bc.model import ModelConfig, build_model
from hiro_msgs_py import launch
from hiro_msgs_py.joints import FINGERS_WITH_DIP, JOINT_INDEX


def closed_loop(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    path = launch.executable_path("hiro_sim", "closed_loop")
    return subprocess.run(
        [str(path), "--ros-args", *args], capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )


def test_refuses_a_missing_checkpoint(tmp_path: Path) -> None:
    res = closed_loop(["-p", f"checkpoint:={tmp_path / 'nope.pt'}"], timeout=60)
    assert res.returncode == 1
    assert "nope.pt' is not a file" in res.stderr + res.stdout


@pytest.mark.parametrize(
    ("args", "why"),
    [
        (["-p", "mode:=fast"], "mode must be one of ('lockstep', 'realtime')"),
        (["-p", "baselines:=[never_step,ceiling]"], "baselines must be distinct names of"),
        (["-p", "task_checkpoints:=[cup]"], "task_checkpoints entries must be 'task=path'"),
        (["-p", "baselines:=[replay]"], "the replay baseline needs -p demonstrations:=DIR"),
        (["-p", "tasks:=[cup]", "-p", "task_checkpoints:=[cup=/nope/cup.pt]"], "'/nope/cup.pt' is not a file"),
    ],
)
def test_refuses_bad_parameters(tmp_path: Path, args: list[str], why: str) -> None:
    ckpt = pip_stepping_checkpoint(tmp_path / "any.pt")
    res = closed_loop(["-p", f"checkpoint:={ckpt}", "-p", f"output_dir:={tmp_path / 'out'}", *args], timeout=60)
    assert res.returncode == 1 and why in res.stderr + res.stdout, res.stdout + res.stderr
    assert not (tmp_path / "out" / "episodes.csv").exists()


def test_exits_non_zero_when_no_simulator_runs(tmp_path: Path) -> None:
    ckpt = pip_stepping_checkpoint(tmp_path / "any.pt")  # a usable one: refused files stop earlier
    res = closed_loop(
        [
            "-p",
            f"checkpoint:={ckpt}",
            "-p",
            "tasks:=[cup]",
            "-p",
            "service_timeout_s:=2.0",
            "-p",
            f"output_dir:={tmp_path / 'out'}",
        ],
        timeout=60,
    )
    assert res.returncode == 1, res.stdout + res.stderr
    assert "no simulator" in res.stderr and "select_task" in res.stderr
    assert not (tmp_path / "out" / "success.md").exists()


def pip_stepping_checkpoint(path: Path) -> Path:
    """An untrained network whose output bias makes it step the four PIPs on every image."""
    torch.manual_seed(0)
    cfg = ModelConfig()
    model = build_model(cfg)
    last = [m for m in model.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(-20.0)
        for finger in FINGERS_WITH_DIP:
            last.bias[JOINT_INDEX[f"{finger}_pip"]] = 20.0
    return save_checkpoint(path, model, make_meta(cfg, LabelRule(), "test", epoch=0))


@pytest.mark.slow
def test_one_cup_episode_per_policy_against_the_sim(start_exe, tmp_path: Path) -> None:
    ckpt = pip_stepping_checkpoint(tmp_path / "pips.pt")
    start_exe(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=realtime", "-p", "task:=cup"],
        ready=r"sim ready",
        timeout=120.0,
    )
    out_dir = tmp_path / "eval"
    args = ["-p", f"checkpoint:={ckpt}", "-p", "tasks:=[cup]", "-p", "episodes_per_task:=1", "-p", "seed:=7"]
    args += ["-p", f"output_dir:={out_dir}", "-p", "baseline:=true"]
    # the default mode, lockstep, needs a lockstep sim: refused with the reason, nothing run
    res = closed_loop(args, timeout=120)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "mode lockstep needs the sim in time_mode lockstep, it runs 'realtime'" in res.stderr
    assert not (out_dir / "episodes.csv").exists()
    res = closed_loop([*args, "-p", "mode:=realtime"], timeout=240)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "[cup 1/1] policy: " in res.stdout and "[cup 1/1] never_step: " in res.stdout
    assert "stopped the policy (exit code 0)" in res.stdout
    md = (out_dir / "success.md").read_text()
    assert md.startswith("Evaluation mode: **realtime**")
    assert "| task | policy successes/N | never_step successes/N | paper rate |" in md
    assert (out_dir / "success.png").read_bytes()[:4] == b"\x89PNG"
    rows = {r["label"]: r for r in csv.DictReader(io.StringIO((out_dir / "episodes.csv").read_text()))}
    assert rows["policy"]["seed"] == rows["never_step"]["seed"]
    assert rows["policy"]["mode"] == rows["never_step"]["mode"] == "realtime"
    # ~15 images/s over a ~13 s episode, 4 PIP steps each: the policy process drove the sim.
    assert int(rows["policy"]["steps"]) > 4 * 50, rows
    assert int(rows["never_step"]["steps"]) == 0, rows
    assert "lift" in rows["policy"]["note"]  # the sim's detector answered
