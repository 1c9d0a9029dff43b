"""Hostile traffic over DDS beside the installed ``closed_loop`` (lockstep, the never-step baseline)
and the ``sim`` it scores on: ``closed_loop``'s subscriptions (``joint_step``, which it counts,
and ``camera/camera_info``, which it answers) and the simulator's answers get, all through an
episode, malformed joint steps at any stamp (zero included: the first frame's), well-formed
all-true joint steps and camera infos at stamps no frame has (now, the future).

None of it may count: the episode must run to its end (exit 0, not aborted), with no joint step
applied and no frame missed (the never-step baseline's row is that of a quiet run), the
simulator dropping what is stamped for no frame (``task_status``) and refusing, without taking
it as the frame's answer, a malformed one that has the awaited stamp.  ``pytest -s`` prints the cases sent.
"""

from __future__ import annotations

import csv
import io
import itertools
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hiro_msgs_py import topics
from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS
from hiro_msgs_py.qos import CAMERA_PUBLISHER_QOS, COMMAND_QOS, to_rclpy

from .cases import Tally, all_joint_step_cases, joint_step
from .rigs import DiagWatch, matched_publisher, start_sim_rig

pytestmark = pytest.mark.e2e

TALLY = Tally("closed_loop")
HOSTILE_HZ = 50.0


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


def test_hostile_traffic_through_a_lockstep_episode(start_exe: Any, ros_node: Any, tmp_path: Path) -> None:
    from sensor_msgs.msg import CameraInfo

    from hiro_interfaces.msg import JointStep
    from hiro_interfaces.srv import GetTaskStatus
    from hiro_sim.lockstep import parse_status

    rig = start_sim_rig(start_exe, ros_node, ["time_mode:=lockstep", "camera_rate_hz:=15.0"], min_states=0)
    steps = matched_publisher(ros_node, JointStep, topics.JOINT_STEP, COMMAND_QOS)
    now_ns = time.time_ns()
    well_formed = [joint_step(list(JOINT_NAMES), [True] * NUM_JOINTS, kind) for kind in ("now", "future")]
    infos = []
    for ns in (now_ns, 2**31 * 10**9 - 1):
        info = CameraInfo(height=160, width=320)
        info.header.stamp.sec, info.header.stamp.nanosec = divmod(ns, 10**9)
        infos.append(info)
    hostile = [(steps, c.msg) for c in all_joint_step_cases()] + [(steps, m) for m in well_formed]
    traffic = itertools.cycle([*hostile, *[(None, i) for i in infos]])
    out_dir = tmp_path / "eval"
    params = ["mode:=lockstep", "tasks:=[cup]", "episodes_per_task:=1", "seed:=7", f"output_dir:={out_dir}"]
    params += ["baselines:=[never_step]", "service_timeout_s:=30.0"]
    diag = DiagWatch(ros_node, "closed-loop evaluation").attach()
    evaluation = start_exe("hiro_sim", "closed_loop", ["--ros-args", *[a for p in params for a in ("-p", p)]])
    info_pub = ros_node.node.create_publisher(CameraInfo, topics.CAMERA_INFO, to_rclpy(CAMERA_PUBLISHER_QOS))
    sent = 0
    deadline = time.monotonic() + 400.0
    while evaluation.running():
        if time.monotonic() > deadline:
            pytest.fail(f"closed_loop did not finish; output:\n{evaluation.tail()}")
        pub, msg = next(traffic)
        (pub or info_pub).publish(msg)
        sent += 1
        ros_node.spin_for(1.0 / HOSTILE_HZ)
    assert evaluation.popen.wait(5) == 0, evaluation.tail()
    rows = list(csv.DictReader(io.StringIO((out_dir / "episodes.csv").read_text())))
    assert len(rows) == 1 and rows[0]["label"] == "never_step", rows
    row = rows[0]
    assert row["outcome"] != "aborted" and row["steps"] == "0" and row["missed_frames"] == "0", row
    status = ros_node.call(ros_node.node.create_client(GetTaskStatus, topics.TASK_STATUS), GetTaskStatus.Request())
    counters = parse_status(status.message)
    assert rig.proc.running() and counters is not None and counters.dropped > 0, status.message
    ignored = re.search(r"malformed joint_step messages ignored: (\d+)", evaluation.output())
    assert ignored is not None and int(ignored.group(1)) > 0, evaluation.tail()  # counted as such, not as steps
    reported = [int(d["joint_steps_ignored"]) for d in diag.history]  # and in its own /diagnostics
    assert reported and max(reported) > 0, diag.history[-3:]
    print(f"\nclosed_loop: {sent} hostile messages through the episode: {row['outcome']}, {row['note']}")
    TALLY.add("joint_step + camera_info during an episode", sent)
