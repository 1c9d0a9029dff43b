"""The `hiro` command (after `source env.sh`) lists and starts the installed executables."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.harness import executable_path

ROOT = Path(__file__).resolve().parents[1]

# The node executables every package promises (README); `ros2 run <pkg> <exe>` must find them.
NODE_EXECUTABLES = [
    ("hiro_kinematics", "fk_server"),
    ("hiro_driver", "driver"),
    ("hiro_driver", "mcu_emulator"),
    ("hiro_sim", "sim"),
    ("hiro_teach", "recorder"),
    ("hiro_teach", "replay"),
    ("hiro_bc", "train"),
    ("hiro_bc", "policy"),
]


def run_in_env(command: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """Run ``command`` in a fresh bash that sources env.sh, like a user would."""
    return subprocess.run(
        ["bash", "-c", f"source '{ROOT}/env.sh' && {command}"],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


@pytest.mark.parametrize(("package", "exe"), NODE_EXECUTABLES)
def test_executable_resolves_like_ros2_run(package, exe):
    path = executable_path(package, exe)
    assert path.parent == Path(path.parents[2]) / "lib" / package
    assert os.access(path, os.X_OK)


def test_hiro_list_shows_every_installed_executable():
    result = run_in_env("hiro list")
    assert result.returncode == 0, result.stderr
    listed = {tuple(line.split()) for line in result.stdout.splitlines()[1:] if line.strip()}
    for package, exe in NODE_EXECUTABLES:
        assert (package, exe) in listed, f"`hiro list` misses {package} {exe}:\n{result.stdout}"
    for package, exe in listed:
        assert executable_path(package, exe).is_file()


def test_hiro_unknown_executable_is_a_clear_error():
    result = run_in_env("hiro no_such_node")
    assert result.returncode == 2
    assert "no hiro executable 'no_such_node'" in result.stderr


def test_hiro_starts_a_node_that_serves_across_processes(ros_node):
    """`hiro fk_server` runs the same entry point as `ros2 run hiro_kinematics fk_server`."""
    from hiro_interfaces.srv import ForwardKinematics
    from hiro_msgs_py.conversions import arrays_to_joint_state

    proc = subprocess.Popen(
        ["bash", "-c", f"source '{ROOT}/env.sh' && exec hiro hiro_kinematics fk_server"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        client = ros_node.node.create_client(ForwardKinematics, "forward_kinematics")
        request = ForwardKinematics.Request(joint_state=arrays_to_joint_state([0.0] * 15))
        response = ros_node.call(client, request, timeout=30.0)
        assert response.success, response.message
        assert list(response.finger_names) == ["thumb", "index", "middle", "ring", "little"]
        assert len(response.fingertip_poses) == 5
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        time.sleep(0.1)


def test_test_file_names_are_unique():
    """pytest imports test modules by basename (rootdir-relative prepend mode): no two alike."""
    names = [p.name for p in ROOT.glob("hiro_*/test/test_*.py")] + [p.name for p in ROOT.glob("tests/test_*.py")]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
