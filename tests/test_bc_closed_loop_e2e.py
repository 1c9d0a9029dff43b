"""End to end, as the issue's "Done when": simulator demonstrations recorded with the recorder ->
``train`` -> ``policy`` in the simulator grasps the cup more often than a policy that never steps.

Every step is an installed executable in its own process, over real DDS:

1. ``hiro_sim sim`` (realtime: in fast mode the wearer node lags the simulator on a loaded
   2-core machine) + ``hiro_teach recorder``; ``hiro_sim wearer`` demonstrates the cup DEMOS
   times in TEACH mode and the recorder writes one MCAP bag per episode;
2. ``hiro_bc train`` on the successful demonstrations (a small schedule, 2 threads);
3. ``hiro_sim sim`` (lockstep: every camera frame waits for its answer, so the counts do not
   depend on the load) and ``hiro_sim closed_loop`` for the cup with the three baselines on
   the same seeds: never-step, the open-loop replay of the nearest recorded demonstration
   (these bags), and the scripted wearer.

The counts are printed (``pytest -s`` shows them) and the policy's cup successes must exceed
the never-step baseline's; the replay and the wearer must have run on the same seeds.  About
8 minutes on a quiet 2-core machine; training slows ~8x on a loaded one, hence the long
timeouts.  The schedule (30 epochs x 10 steps: a training loss near 0.10), 8 demonstrations
and 5 evaluation episodes: the mug is hooked and held against the opposing thumb, which the
policy learns on some of the seeded object poses (1 of the first 3 held-out seeds measured;
the scripted wearer itself 2 of 3).
"""

from __future__ import annotations

import csv
import io
import re
import subprocess
import time
from pathlib import Path

import pytest

from hiro_msgs_py import launch

DEMOS = 8
EVAL_EPISODES = 5
TRAIN = [
    "--epochs",
    "30",
    "--steps-per-epoch",
    "10",
    "--batch-size",
    "32",
    "--threads",
    "2",
    "--val-fraction",
    "0",
    "--no-progress",
    "--seed",
    "0",
]


def run_exe(package: str, exe: str, args: list[str], timeout: float, log: Path) -> str:
    """Run an installed executable to completion; fail the test with its output if it fails."""
    path = launch.executable_path(package, exe)
    try:
        proc = subprocess.run(
            [str(path), *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            timeout=timeout,
            start_new_session=True,
        )
    except subprocess.TimeoutExpired as err:
        out = err.stdout if isinstance(err.stdout, str) else (err.stdout or b"").decode(errors="replace")
        pytest.fail(f"{package} {exe} took longer than {timeout:.0f} s; output:\n{out[-4000:]}")
    log.write_text(proc.stdout)
    if proc.returncode != 0:
        pytest.fail(f"{package} {exe} exited {proc.returncode}; output:\n{proc.stdout[-4000:]}")
    return proc.stdout


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_demonstrations_train_policy_beats_never_step(start_exe, tmp_path: Path) -> None:
    t0 = time.monotonic()
    bags = tmp_path / "bags"
    # 1. teach and record
    # realtime: in fast mode the wearer node lags the simulator on a loaded 2-core machine
    sim = start_exe(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=realtime", "-p", "task:=cup"],
        ready=r"sim ready",
        timeout=120.0,
    )
    recorder = start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={bags}", "-p", "session_name:=demos"],
        ready=r"recorder ready",
        timeout=60.0,
    )
    wearer = start_exe(
        "hiro_sim",
        "wearer",
        launch.ros_args(tasks=["cup"], episodes_per_task=DEMOS, seed=1, record=True, service_timeout_s=30.0),
    )
    done = wearer.wait_for_output(r"\[wearer\] done: cup (\d+)/(\d+)", timeout=600.0)
    demo_ok = int(done.group(1))
    assert wearer.popen.wait(10.0) == 0, wearer.tail()
    assert recorder.stop() == 0, recorder.tail()
    sim.stop()
    saved = re.findall(r"saved (\S+episode_\d+) \((\d+) messages", wearer.output())
    assert len(saved) == DEMOS and all(int(n) > 0 for _, n in saved), wearer.tail()
    print(f"\n[e2e] {DEMOS} demonstrations recorded, {demo_ok} successful ({time.monotonic() - t0:.0f} s)")
    # train uses successful demonstrations only: without one there is nothing to learn from
    assert demo_ok > 0, f"the virtual wearer lifted the cup in 0/{DEMOS} demonstrations:\n{wearer.tail()}"

    # 2. train
    run_dir = tmp_path / "run"
    out = run_exe(
        "hiro_bc",
        "train",
        [
            "--data",
            str(bags / "demos"),
            "--out",
            str(run_dir),
            "--task",
            "cup",
            "--cache-dir",
            str(tmp_path / "cache"),
            *TRAIN,
        ],
        timeout=1200.0,
        log=tmp_path / "train.log",
    )
    checkpoint = run_dir / "best.pt"
    assert checkpoint.is_file() and (run_dir / "loss.png").is_file(), out[-2000:]
    print(
        f"[e2e] trained ({time.monotonic() - t0:.0f} s): "
        f"{[line for line in out.splitlines() if line.startswith('epoch')][-1]}"
    )

    # 3. evaluate in the simulator (lockstep)
    start_exe(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=lockstep", "-p", "task:=cup"],
        ready=r"sim ready",
        timeout=120.0,
    )
    eval_dir = tmp_path / "eval"
    out = run_exe(
        "hiro_sim",
        "closed_loop",
        [
            "--ros-args",
            "-p",
            f"task_checkpoints:=[cup={checkpoint}]",
            "-p",
            "tasks:=[cup]",
            "-p",
            f"episodes_per_task:={EVAL_EPISODES}",
            "-p",
            "seed:=1001",
            "-p",
            f"output_dir:={eval_dir}",
            "-p",
            "baselines:=[never_step,replay,wearer]",
            "-p",
            f"demonstrations:={bags}",
        ],
        timeout=1500.0,
        log=tmp_path / "closed_loop.log",
    )
    labels = ("policy", "never_step", "replay", "wearer")
    for k in range(1, EVAL_EPISODES + 1):
        for label in labels:
            assert re.search(rf"\[cup {k}/{EVAL_EPISODES}\] {label}: (success|failure)", out), out
    for name in ("success.md", "success.csv", "success.png", "episodes.csv"):
        assert (eval_dir / name).is_file(), name
    row = next(r for r in csv.DictReader(io.StringIO((eval_dir / "success.csv").read_text())) if r["task"] == "cup")
    policy, baseline = int(row["policy_successes"]), int(row["never_step_successes"])
    episodes = list(csv.DictReader(io.StringIO((eval_dir / "episodes.csv").read_text())))
    assert all(int(e["steps"]) == 0 for e in episodes if e["label"] == "never_step")
    assert all(e["mode"] == "lockstep" and e["outcome"] in ("success", "failure") for e in episodes), episodes
    seeds = {label: [e["seed"] for e in episodes if e["label"] == label] for label in labels}
    assert all(len(v) == EVAL_EPISODES and v == seeds["policy"] for v in seeds.values()), seeds
    print(
        f"[e2e] cup: policy {policy}/{EVAL_EPISODES}, never-step {baseline}/{EVAL_EPISODES}, replay "
        f"{row['replay_successes']}/{EVAL_EPISODES}, wearer {row['wearer_successes']}/{EVAL_EPISODES} "
        f"(demonstrations {demo_ok}/{DEMOS} successful; {time.monotonic() - t0:.0f} s in all)"
    )
    print((eval_dir / "success.md").read_text())
    assert policy > baseline, (eval_dir / "episodes.csv").read_text()
