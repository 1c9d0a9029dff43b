"""Fig. 9's method 1 through ROS, for one object: the installed ``sim`` (realtime), ``recorder``
and ``wearer`` record a demonstration to a real bag; ``select_task`` resets the scene to the
same object pose; the installed ``replay`` streams the bag's ``joint_states`` as
``joint_command`` through the simulated driver's PID while this test drives the rail on the
task's profile (the rig's rail is part of the set-up, not of the demonstration); the
simulator's detector scores the replay (``task_status``).  The in-process form of the same
experiment, over 10 seeds per object, is ``hiro_sim.experiments.teach_replay``."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

TASK = "toy_ball"
WEARER_SEED = 1
EPISODE_SEED = 1001
"""The wearer node's episode seed for ``seed:=1``, one task, one episode
(``hiro_sim.wearer.episode_plan``)."""
LEAD_IN_S = 1.0


@pytest.mark.e2e
@pytest.mark.slow
def test_demonstration_recorded_through_ros_is_replayed_and_scored(start_exe, ros_node, tmp_path: Path) -> None:
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from hiro_interfaces.srv import GetTaskStatus, SelectTask
    from hiro_msgs_py import node_utils
    from hiro_msgs_py import qos as Q
    from hiro_msgs_py import topics as T
    from hiro_sim.experiments import teach_replay
    from hiro_sim.sim_runner import HandSimRunner
    from hiro_sim.simulation import Simulation
    from hiro_sim.wearer import VirtualWearer

    start_exe(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=realtime", "-p", f"task:={TASK}", "-p", "camera_rate_hz:=0.0"],
        ready=r"sim ready",
        timeout=60.0,
    )
    start_exe("hiro_teach", "recorder", ["--ros-args", "-p", f"output_dir:={tmp_path}", "-p", "session_name:=fig9"])
    wearer = start_exe(
        "hiro_sim",
        "wearer",
        ["--ros-args", "-p", f"tasks:=[{TASK}]", "-p", "episodes_per_task:=1", "-p", f"seed:={WEARER_SEED}"],
    )
    wearer.wait_for_output(rf"\[wearer\] done: {TASK} [01]/1", timeout=120.0)
    demo_ok = f"[{TASK} 1/1] success" in wearer.output()
    saved = re.search(r"saved (\S+) \((\d+) messages, (\d+) dropped\)", wearer.output())
    assert saved and int(saved.group(3)) == 0, wearer.output()[-2000:]
    bag = Path(saved.group(1))
    assert wearer.popen.wait(timeout=10) == 0

    node = ros_node.node
    select = node.create_client(SelectTask, T.SELECT_TASK)
    status = node.create_client(GetTaskStatus, T.TASK_STATUS)
    rail_pub = node_utils.create_publisher(node, Float64, T.RAIL_COMMAND, Q.COMMAND_QOS)
    first_command: list[float] = []
    node_utils.create_subscription(
        node,
        JointState,
        T.JOINT_COMMAND,
        lambda _m: first_command or first_command.append(time.monotonic()),
        Q.COMMAND_QOS,
    )
    res = ros_node.call(select, SelectTask.Request(task=TASK, seed=EPISODE_SEED), timeout=20.0)
    assert res.success, res.message
    rail = VirtualWearer(TASK, EPISODE_SEED).rail
    rail_pub.publish(Float64(data=float(rail.target(0.0))))

    replay = start_exe(
        "hiro_teach",
        "replay",
        ["--ros-args", "-p", f"bag:={bag}", "-p", f"lead_in_s:={LEAD_IN_S}", "-p", "settle_s:=0.5"],
    )
    assert ros_node.spin_until(lambda: bool(first_command), timeout=30.0), replay.output()[-2000:]
    t0 = first_command[0] + LEAD_IN_S  # the replay sends the first recorded sample then
    deadline = time.monotonic() + rail.duration + 60.0
    while time.monotonic() - t0 < rail.duration + 1.0:  # the rail on its profile, 50 Hz
        assert time.monotonic() < deadline, "the replay did not finish"
        rail_pub.publish(Float64(data=float(rail.target(max(0.0, time.monotonic() - t0)))))
        ros_node.spin_for(0.02)
    assert replay.popen.wait(timeout=60) == 0, replay.output()[-2000:]
    assert "rms deg" in replay.output()
    result = ros_node.call(status, GetTaskStatus.Request(), timeout=10.0)
    assert result.task == TASK
    # The same episode in-process (hiro_sim.experiments.teach_replay): ROS, the recorder and the
    # bag change nothing of the outcome, of the demonstration or of its replay.
    runner = HandSimRunner(Simulation(TASK, seed=EPISODE_SEED))
    rec = teach_replay.teach(runner, TASK, EPISODE_SEED)
    replay_ok, detail, _rms = teach_replay.replay(runner, TASK, EPISODE_SEED, rec)
    assert demo_ok == rec.demo_success, (wearer.output()[-1500:], rec.demo_detail)
    assert result.task_success == replay_ok, (result.detail, detail)
