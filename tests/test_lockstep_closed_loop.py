"""Lockstep evaluation over real processes: the installed ``sim`` (``time_mode:=lockstep``),
``closed_loop`` and the ``hiro_bc policy`` it starts, over real DDS.

* Determinism: the same checkpoint and seeds, evaluated three times on fresh simulators (the
  third time with a CPU hog busy-looping on every core), give the same per-episode outcome,
  joint-step count and frame count, with no frame missed.  The checkpoint is an untrained
  network whose four PIP outputs sit near the threshold, so which frames step depends on the
  image: a step applied one frame late would change the count.
* The simulator killed (SIGKILL) during an episode: ``closed_loop`` stops within its service
  timeout, records that episode as ``aborted`` (not a failure: N = 0 for it), writes the
  tables and exits 1.
"""

from __future__ import annotations

import csv
import io
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

from hiro_bc.checkpoint import make_meta, save_checkpoint
from hiro_bc.labels import LabelRule
from hiro_bc.model import ModelConfig, build_model
from hiro_msgs_py import launch
from hiro_msgs_py.joints import FINGERS_WITH_DIP, JOINT_INDEX

EPISODES = 2
SIM = ["--ros-args", "-p", "time_mode:=lockstep", "-p", "task:=cup"]
WEIGHT_SCALE = 1000.0
PIP_BIAS = {"index": 0.0, "middle": 0.0, "ring": 8.45, "little": 2.4}
"""Output-layer scale and PIP biases of the image-dependent checkpoint: with torch seed 0 the
ring and little PIP logits of cup camera images then straddle 0 (measured: they move by
~2 and ~3 as the hand descends and closes), the other joints never step."""


def image_dependent_checkpoint(path: Path) -> Path:
    torch.manual_seed(0)
    cfg = ModelConfig()
    model = build_model(cfg)
    last = [m for m in model.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.mul_(WEIGHT_SCALE)
        last.bias.fill_(-40.0)
        for finger in FINGERS_WITH_DIP:
            last.bias[JOINT_INDEX[f"{finger}_pip"]] = PIP_BIAS[finger]
    return save_checkpoint(path, model, make_meta(cfg, LabelRule(), "test", epoch=0))


def closed_loop_args(checkpoint: Path, out_dir: Path, *extra: str) -> list[str]:
    return [
        "--ros-args",
        "-p",
        "mode:=lockstep",
        "-p",
        f"task_checkpoints:=[cup={checkpoint}]",
        "-p",
        "tasks:=[cup]",
        "-p",
        f"episodes_per_task:={EPISODES}",
        "-p",
        "seed:=7",
        "-p",
        f"output_dir:={out_dir}",
        *extra,
    ]


def run_closed_loop(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    path = launch.executable_path("hiro_sim", "closed_loop")
    return subprocess.run(
        [str(path), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )


def episodes(out_dir: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO((out_dir / "episodes.csv").read_text())))


def fingerprint(rows: list[dict[str, str]]) -> list[tuple[str, ...]]:
    """What must not depend on the load: per episode task, seed, label, outcome, steps,
    missed frames, the frame count and the note (the success detector's lift and hold
    figures, from the simulator)."""
    out = []
    for r in rows:
        frames = re.search(r"(\d+) frames", r["note"])
        assert frames is not None, r
        key = ("task", "seed", "label", "outcome", "steps", "missed_frames")
        out.append((*(r[k] for k in key), frames.group(1), r["note"]))
    return out


@pytest.fixture
def cpu_hog() -> Iterator[None]:
    """One busy-looping process per core, killed afterwards."""
    hogs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
        for _ in range(os.cpu_count() or 2)
    ]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait(10)


def evaluate_once(start_exe, checkpoint: Path, out_dir: Path) -> list[tuple[str, ...]]:
    sim = start_exe("hiro_sim", "sim", SIM, ready=r"sim ready", timeout=180.0)
    t0 = time.monotonic()
    res = run_closed_loop(closed_loop_args(checkpoint, out_dir, "-p", "baselines:=[never_step]"), timeout=900)
    sim.stop()
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    print(f"\n[lockstep] {out_dir.name}: {time.monotonic() - t0:.0f} s\n{(out_dir / 'success.md').read_text()}")
    return fingerprint(episodes(out_dir))


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_lockstep_is_deterministic_with_and_without_a_cpu_hog(start_exe, tmp_path: Path, request) -> None:
    ckpt = image_dependent_checkpoint(tmp_path / "mixed.pt")
    first = evaluate_once(start_exe, ckpt, tmp_path / "a")
    second = evaluate_once(start_exe, ckpt, tmp_path / "b")
    request.getfixturevalue("cpu_hog")
    loaded = evaluate_once(start_exe, ckpt, tmp_path / "hog")
    assert first == second == loaded, (first, second, loaded)
    policy = [row for row in first if row[2] == "policy"]
    baseline = [row for row in first if row[2] == "never_step"]
    assert len(policy) == len(baseline) == EPISODES
    assert all(row[5] == "0" for row in first), first  # no frame missed
    assert all(row[4] == "0" for row in baseline), baseline
    # the policy stepped on some frames and not on others: its steps depend on the images
    for row in policy:
        steps, frames = int(row[4]), int(row[6])
        assert 0 < steps < len(FINGERS_WITH_DIP) * frames, row


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_killed_simulator_aborts_the_episode_without_scoring_it(start_exe, tmp_path: Path) -> None:
    ckpt = image_dependent_checkpoint(tmp_path / "mixed.pt")
    sim = start_exe("hiro_sim", "sim", SIM, ready=r"sim ready", timeout=180.0)
    out_dir = tmp_path / "eval"
    evaluation = start_exe(
        "hiro_sim",
        "closed_loop",
        closed_loop_args(ckpt, out_dir, "-p", "service_timeout_s:=5.0"),
        ready=r"starting hiro_bc policy",
        timeout=120.0,
    )
    sim.wait_for_output(r"task cup, seed \d+", timeout=120.0)  # select_task: the first episode began
    time.sleep(3.0)
    assert evaluation.running(), evaluation.tail()
    os.killpg(sim.popen.pid, signal.SIGKILL)
    killed = time.monotonic()
    code = evaluation.popen.wait(timeout=120.0)
    took = time.monotonic() - killed
    out = evaluation.output()
    assert code == 1, out
    assert re.search(r"\[closed_loop\] aborted: .*did the simulator stop\?", out), out
    rows = episodes(out_dir)
    assert rows[-1]["outcome"] == "aborted" and rows[-1]["label"] == "policy", rows
    assert all(r["outcome"] != "failure" for r in rows), rows  # nothing scored as a policy failure
    table = next(csv.DictReader(io.StringIO((out_dir / "success.csv").read_text())))
    assert table["policy_aborted"] == "1" and int(table["policy_episodes"]) == len(rows) - 1, table
    assert "aborted" in (out_dir / "success.md").read_text()
    print(f"\n[lockstep] killed sim: closed_loop exited {code} {took:.1f} s after the kill")
    assert took < 60.0
