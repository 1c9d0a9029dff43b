"""Record a commanded motion of the hand, then ``replay`` the episode through its PID.

Backends, as separate processes: hiro_driver's ``mcu_emulator`` + ``driver``, and hiro_sim's
``sim``; with hiro_teach's ``recorder`` and ``replay``.  A backend that is not installed fails
its test.  Also runs ``episodes`` on the recorded session.
"""

from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import arrays_to_joint_state
from hiro_msgs_py.joints import JOINT_NAMES
from hiro_teach import bag_io

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def test_record_driver_then_replay_reports_tracking_error(ros_node, start_exe, tmp_path):
    link, control = str(tmp_path / "mcu"), str(tmp_path / "mcu.sock")
    start_exe(
        "hiro_driver",
        "mcu_emulator",
        ["--link", link, "--control", control, "--seed", "7"],
        ready=r"mcu_emulator: ready",
    )
    start_exe("hiro_driver", "driver", ["--ros-args", "-p", f"port:={link}"], ready=r"board connected")
    record_and_replay(ros_node, start_exe, tmp_path, max_rms_deg=5.0)


def test_record_sim_then_replay_reports_tracking_error(ros_node, start_exe, tmp_path):
    from sensor_msgs.msg import JointState

    got: list[int] = []
    ros_node.node.create_subscription(JointState, T.JOINT_STATES, lambda m: got.append(1), Q.to_rclpy(Q.STATE_QOS))
    start_exe(
        "hiro_sim",
        "sim",
        [],
        env={"MUJOCO_GL": "egl"},
        ready=lambda: ros_node.spin_until(lambda: len(got) > 10, 0.1),
        timeout=60,
    )
    record_and_replay(ros_node, start_exe, tmp_path, max_rms_deg=5.0)


def record_and_replay(ros_node, start_exe, tmp_path: Path, max_rms_deg: float) -> None:  # noqa: ANN001
    from ament_index_python.packages import get_package_prefix
    from sensor_msgs.msg import JointState

    from hiro_interfaces.srv import SetMode, StartEpisode, StopEpisode

    start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={tmp_path}", "-p", "session_name:=drv"],
        ready="recorder ready",
    )
    node = ros_node.node
    cmd = node.create_publisher(JointState, T.JOINT_COMMAND, Q.to_rclpy(Q.COMMAND_QOS))
    mode = node.create_client(SetMode, T.SET_MODE)
    start = node.create_client(StartEpisode, T.START_EPISODE)
    stop = node.create_client(StopEpisode, T.STOP_EPISODE)
    res = ros_node.call(mode, SetMode.Request(mode=SetMode.Request.MODE_POSITION))
    assert res.success, res.message

    def target(t: float) -> np.ndarray:
        q = np.zeros(15)
        q[1::3] = 0.35 + 0.25 * math.sin(2 * math.pi * 0.5 * t)  # mcp_pitch
        q[2::3] = 0.30 + 0.20 * math.sin(2 * math.pi * 0.5 * t + 0.5)  # pip
        return q

    def hold(t: float, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            cmd.publish(arrays_to_joint_state(target(t)))
            ros_node.spin_for(0.01)

    hold(0.0, 1.5)  # settle at the start pose
    assert ros_node.call(start, StartEpisode.Request(task="wave", operator_name="test")).success
    t0 = time.monotonic()
    while (t := time.monotonic() - t0) < 3.0:
        cmd.publish(arrays_to_joint_state(target(t)))
        ros_node.spin_for(0.01)
    stopped = ros_node.call(stop, StopEpisode.Request(success_label=True))
    assert stopped.success and stopped.dropped_count == 0, stopped.message
    hold(0.0, 1.0)  # back to the start pose, then hand over to replay
    bag = Path(stopped.bag_path)
    with bag_io.open_episode(bag) as ep:
        traj = ep.joint_trajectory()
        assert len(traj) > 300  # the driver publishes at 200 Hz
        assert np.ptp(traj.position[:, 1]) > 0.2  # the hand really moved

    out = tmp_path / "tracking.yaml"
    replay = start_exe(
        "hiro_teach", "replay", ["--ros-args", "-p", f"bag:={bag}", "-p", f"output:={out}", "-p", "lead_in_s:=0.5"]
    )
    replay.wait_for_output(r"\(lag \d+ ms", timeout=40)
    assert replay.popen.wait(20) == 0, replay.output()
    report = yaml.safe_load(out.read_text())
    assert set(report["joints"]) == set(JOINT_NAMES)
    assert report["samples"] > 300
    for name in JOINT_NAMES:
        # The recording was itself the PID following the same targets: replay reproduces it.
        assert report["joints"][name]["rms_at_lag_deg"] < max_rms_deg, (name, report["joints"][name])
    assert "thumb_mcp_pitch" in replay.output()

    exe = Path(get_package_prefix("hiro_teach")) / "lib" / "hiro_teach" / "episodes"
    table = subprocess.run([str(exe), str(tmp_path / "drv")], capture_output=True, text=True, timeout=60)
    assert table.returncode == 0, table.stderr
    assert "episode_0000" in table.stdout and "/joint_states" in table.stdout
    print(replay.output()[-1500:])
    print(table.stdout)
