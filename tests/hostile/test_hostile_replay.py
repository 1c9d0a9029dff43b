"""Hostile input over DDS to the installed ``replay``: the replayed ``joint_states`` it listens
to while it streams an episode (its only subscription; ``set_mode`` it only calls).

The hand here is the test itself: it serves ``set_mode`` and echoes each ``joint_command`` as
``joint_states``, and between the echoes it publishes hostile joint states.  Each must be
left out of the tracking error, counted by reason (the final report line and ``/diagnostics``
equal the cases sent), logged throttled, and the replay must finish (exit 0) with a finite
tracking error of the valid echoes alone.  ``pytest -s`` prints the cases tried.
"""

from __future__ import annotations

import math
import re
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import arrays_to_joint_state, joint_state_to_arrays
from hiro_msgs_py.joints import JOINT_NAMES

from .cases import Case, Tally, draw_all, fixed_joint_state_cases, joint_state_cases
from .rigs import DiagWatch, matched_publisher

pytestmark = pytest.mark.e2e

TALLY = Tally("replay")
REASON = {"wrong_shape": "wrong_shape", "unknown_names": "bad_names", "non_finite": "non_finite"}
"""replay's reason for each defect of cases.py (out_of_range: beyond +-pi, see below)."""


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


def write_episode(path: Path, seconds: float = 4.0, rate_hz: float = 100.0) -> None:
    """An episode bag of a slow wave of every flexion joint (what replay streams)."""
    from hiro_teach.bag_io import make_typestore
    from hiro_teach.episode_writer import EpisodeWriter, TopicSpec

    js = "sensor_msgs/msg/JointState"
    types = make_typestore()

    def cdr(q: np.ndarray, t: int) -> bytes:
        ty = types.types
        stamp = ty["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        msg = ty[js](
            header=ty["std_msgs/msg/Header"](stamp=stamp, frame_id=""),
            name=list(JOINT_NAMES),
            position=np.asarray(q, dtype=np.float64),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        return bytes(types.serialize_cdr(msg, js))

    hand = load_hand_model(None)
    lo, hi = hand.lower_limits, hand.upper_limits
    w = EpisodeWriter(path, storage="mcap", custom_data={"hiro.task": "cup", "hiro.success": "true"})
    w.open()
    w.add_topic(TopicSpec("/" + T.JOINT_STATES, js))
    t0 = time.time_ns()
    for k in range(int(seconds * rate_hz)):
        q = lo + (0.3 + 0.2 * math.sin(2 * math.pi * 0.5 * k / rate_hz)) * (hi - lo)
        t = t0 + int(k * 1e9 / rate_hz)
        w.write("/" + T.JOINT_STATES, t, cdr(q, t))
    w.close()


def replay_cases() -> list[Case]:
    hand = load_hand_model(None)
    lo, hi = hand.lower_limits, hand.upper_limits
    cases = fixed_joint_state_cases(lo, hi, subset_ok=False) + draw_all(joint_state_cases(lo, hi, subset_ok=False))
    out = []
    for c in cases:
        if c.reason == "out_of_range":
            # replay knows no joint limits: it refuses what no revolute joint reports, |q| > pi
            if max(abs(v) for v in c.msg.position) > math.pi:
                out.append(Case(c.label, c.msg, "out_of_range"))
        else:
            out.append(Case(c.label, c.msg, REASON[c.reason]))
    return out


def test_replayed_joint_states(start_exe: Any, ros_node: Any, tmp_path: Path) -> None:
    from sensor_msgs.msg import JointState

    from hiro_interfaces.srv import SetMode

    bag = tmp_path / "episode_0000"
    write_episode(bag)
    node = ros_node.node
    last: list[np.ndarray] = []
    node.create_subscription(
        JointState, T.JOINT_COMMAND, lambda m: last.append(joint_state_to_arrays(m).position), Q.to_rclpy(Q.COMMAND_QOS)
    )

    def on_set_mode(req: Any, res: Any) -> Any:
        res.success, res.mode, res.message = req.mode == 2, req.mode, "ok"
        return res

    node.create_service(SetMode, T.SET_MODE, on_set_mode)
    out = tmp_path / "tracking.yaml"
    replay = start_exe(
        "hiro_teach",
        "replay",
        ["--ros-args", "-p", f"bag:={bag}", "-p", f"output:={out}", "-p", "lead_in_s:=0.5"]
        + ["-p", "diagnostics_rate_hz:=5.0"],
        ready="replaying",
    )
    diag = DiagWatch(ros_node, "replay: replay").attach()
    # the hand's joint_states (replay waits for a publisher), matched with replay's subscription
    states = matched_publisher(ros_node, JointState, T.JOINT_STATES, Q.STATE_QOS)
    node.create_timer(0.01, lambda: last and states.publish(arrays_to_joint_state(last[-1])))  # the perfect hand
    if not ros_node.spin_until(lambda: bool(last), 30.0):
        pytest.fail(f"replay sent no joint_command; output:\n{replay.tail()}")

    cases = replay_cases()
    pending = list(cases)
    deadline = time.monotonic() + 60.0
    while replay.running():
        if time.monotonic() > deadline:
            pytest.fail(f"replay did not finish; output:\n{replay.tail()}")
        if pending:
            states.publish(pending.pop(0).msg)
        ros_node.spin_for(0.01)
    assert replay.popen.wait(5) == 0, replay.tail()
    assert not pending, f"replay finished before {len(pending)} hostile states were sent"

    text = replay.output()
    m = re.search(r"joint_states rejected: (\d+) \(([^)]*)\)", text)
    assert m, text[-2000:]
    assert int(m.group(1)) == len(cases), m.group(0)
    got = Counter({r: int(n) for r, n in (p.rsplit(" ", 1) for p in m.group(2).split(", "))})
    assert got == Counter(c.reason for c in cases)
    assert diag.history and int(diag.history[-1]["states_rejected"]) == len(cases)
    assert 1 <= text.count("left out of the tracking error") <= 3, "not throttled"

    report = yaml.safe_load(out.read_text())
    errors = [report["joints"][n][k] for n in JOINT_NAMES for k in ("rms_deg", "max_deg", "rms_at_lag_deg")]
    assert all(math.isfinite(e) for e in errors), report
    # no hostile value in it: two poses within +-pi differ by < 360 deg (how well the echo
    # tracks on a loaded machine is not this test's subject; test_replay_e2e measures it)
    assert max(report["joints"][n]["max_deg"] for n in JOINT_NAMES) < 360.0, report
    assert report["samples"] > 100
    TALLY.add("joint_states", len(cases))
