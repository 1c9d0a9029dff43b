"""Untrusted checkpoints given to the installed ``policy``, ``closed_loop``, ``evaluate`` and
``train --resume``: each refused at start, with the reason and a non-zero exit, and nothing of a
pickle payload executed (the same file, loaded unsafely here, does leave its mark).

The bad files derive from a checkpoint that a real ``train`` run writes; the same executables
given that good checkpoint get past loading it (the control of each test).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from hiro_msgs_py import launch
from tests.untrusted import BadFile, assert_refused, bad_checkpoints, run_to_exit, write_sim_episode

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def closed_loop_executable() -> tuple[str, str]:
    """``ros2 run hiro_sim closed_loop`` (the simulator's evaluation runner)."""
    launch.executable_path("hiro_sim", "closed_loop")  # LaunchError when it is not installed
    return "hiro_sim", "closed_loop"


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A session of three sim-like episodes and a real ``train`` run on it (1 epoch)."""
    import subprocess

    base = tmp_path_factory.mktemp("untrusted_checkpoints")
    session = base / "data" / "session"
    session.mkdir(parents=True)
    for i in range(3):
        write_sim_episode(session / f"episode_{i:04d}", index=i)
    run = base / "run"
    cmd = [str(launch.executable_path("hiro_bc", "train")), *train_args(base, session, run), "--epochs", "1"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert res.returncode == 0, res.stdout + res.stderr
    return {"base": base, "data": session, "run": run, "good": run / "last.pt"}


def train_args(base: Path, data: Path, out: Path) -> list[str]:
    return [
        "--data",
        str(data),
        "--out",
        str(out),
        "--steps-per-epoch",
        "2",
        "--batch-size",
        "8",
        "--threads",
        "1",
        "--val-fraction",
        "0.34",
        "--cache-dir",
        str(base / "cache"),
        "--no-progress",
    ]


def assert_payload_is_live(bads: list[BadFile]) -> None:
    """The refusals above can fail: the same payload file, loaded unsafely, runs its code."""
    for bad in bads:
        if bad.marker is not None:
            torch.load(bad.path, weights_only=False)
            assert bad.marker.exists()


def test_policy_refuses_bad_checkpoints(trained, tmp_path: Path, start_exe) -> None:
    bads = bad_checkpoints(trained["good"], tmp_path / "bad")
    for bad in bads:
        code, output = run_to_exit(start_exe, "hiro_bc", "policy", ["--ros-args", "-p", f"checkpoint:={bad.path}"])
        assert_refused(bad, code, output, "policy")
        assert "cannot start" in output
    good = start_exe(
        "hiro_bc", "policy", ["--ros-args", "-p", f"checkpoint:={trained['good']}"], ready=r"policy ready", timeout=90
    )
    assert good.running()
    assert_payload_is_live(bads)


def test_closed_loop_refuses_bad_checkpoints(trained, tmp_path: Path, start_exe) -> None:
    package, exe = closed_loop_executable()
    bads = bad_checkpoints(trained["good"], tmp_path / "bad")
    common = ["-p", "tasks:=[cup]", "-p", "service_timeout_s:=2.0", "-p", f"output_dir:={tmp_path / 'out'}"]
    for bad in bads:
        code, output = run_to_exit(start_exe, package, exe, ["--ros-args", "-p", f"checkpoint:={bad.path}", *common])
        assert_refused(bad, code, output, exe)
        assert "cannot start" in output and "select_task" not in output  # before any sim call
    # the good checkpoint passes; with no simulator running it then stops for that reason
    code, output = run_to_exit(start_exe, package, exe, ["--ros-args", "-p", f"checkpoint:={trained['good']}", *common])
    assert code == 1 and "no simulator" in output, output
    assert_payload_is_live(bads)


def test_evaluate_refuses_bad_checkpoints(trained, tmp_path: Path, start_exe) -> None:
    bads = bad_checkpoints(trained["good"], tmp_path / "bad")
    cache = ["--cache-dir", str(trained["base"] / "cache")]
    for bad in bads:
        code, output = run_to_exit(
            start_exe, "hiro_bc", "evaluate", ["--checkpoint", str(bad.path), "--data", str(trained["data"]), *cache]
        )
        assert_refused(bad, code, output, "evaluate")
        assert output.lstrip().startswith("evaluate: "), output
    code, output = run_to_exit(
        start_exe, "hiro_bc", "evaluate", ["--checkpoint", str(trained["good"]), "--data", str(trained["data"]), *cache]
    )
    assert code == 0 and "frames of 1 episodes" in output, output
    assert_payload_is_live(bads)


def test_train_resume_refuses_bad_checkpoints(trained, tmp_path: Path, start_exe) -> None:
    bads = bad_checkpoints(trained["good"], tmp_path / "bad")
    for bad in bads:
        out = tmp_path / f"run_{bad.path.stem}"
        code, output = run_to_exit(
            start_exe,
            "hiro_bc",
            "train",
            [*train_args(trained["base"], trained["data"], out), "--epochs", "2", "--resume", str(bad.path)],
        )
        assert_refused(bad, code, output, "train --resume")
        assert "dataset " not in output, "refused only after the bags were decoded"
        assert not (out / "last.pt").exists()
    out = tmp_path / "resumed"
    code, output = run_to_exit(
        start_exe,
        "hiro_bc",
        "train",
        [*train_args(trained["base"], trained["data"], out), "--epochs", "2", "--resume", str(trained["good"])],
    )
    assert code == 0 and "at epoch 2" in output, output
    assert (out / "last.pt").is_file()
    assert_payload_is_live(bads)
