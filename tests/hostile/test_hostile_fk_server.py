"""Hostile input over DDS to the installed ``fk_server``: its ``joint_states`` subscription and
its ``forward_kinematics`` / ``inverse_kinematics`` services.

Every case has one defect and must be refused: a dropped joint state publishes no fingertip
pose, a request answers ``success=false`` with the reason; each is counted by error class in
``/diagnostics`` (the deltas equal the cases sent), the warnings are throttled, and a valid
joint state / request right after is served.  ``pytest -s`` prints the cases tried.
"""

from __future__ import annotations

import math
import re
import time
from collections import Counter
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import strategies as st

from hiro_kinematics.fk import forward_kinematics
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import arrays_to_joint_state
from hiro_msgs_py.joints import FINGER_NAMES
from hiro_msgs_py.qos import STATE_QOS

from .cases import NAME_TEXT, NON_FINITE, Case, Tally, draw_all, fixed_joint_state_cases, joint_state_cases
from .rigs import DiagWatch, matched_publisher, publish_all

pytestmark = pytest.mark.e2e

TALLY = Tally("fk_server")
ERROR_CLASS = {
    "wrong_shape": "JointValueError",
    "unknown_names": "JointNameError",
    "non_finite": "JointInputError",
    "out_of_range": "JointLimitError",
}
"""The error class fk_server counts (``rejected_<what>_<class>``) for each defect of cases.py."""


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


@pytest.fixture(scope="module")
def hand() -> Any:
    return load_hand_model(None)


@pytest.fixture
def server(start_exe: Any, ros_node: Any) -> tuple[Any, DiagWatch]:
    proc = start_exe("hiro_kinematics", "fk_server", ["--ros-args", "-p", "diagnostics_rate_hz:=5.0"], ready="ready")
    diag = DiagWatch(ros_node, "fk_server: kinematics").attach()
    if not ros_node.spin_until(lambda: bool(diag.history), 15.0):
        pytest.fail(f"no /diagnostics from fk_server; output:\n{proc.tail()}")
    return proc, diag


def joint_cases(hand: Any) -> list[Case]:
    lo, hi = hand.lower_limits, hand.upper_limits
    return fixed_joint_state_cases(lo, hi, subset_ok=False) + draw_all(joint_state_cases(lo, hi, subset_ok=False))


def rejected(diag: DiagWatch, what: str) -> Counter[str]:
    prefix = f"rejected_{what}_"
    return Counter({k[len(prefix) :]: int(v) for k, v in diag.last().items() if k.startswith(prefix)})


def wait_counted(diag: DiagWatch, what: str, before: Counter[str], cases: list[Case]) -> None:
    """The per-class refusals of ``what`` grew by exactly the cases' (one report later too)."""
    expected = Counter(ERROR_CLASS[c.reason] for c in cases)
    diag.wait(lambda d: sum(rejected_from(d, what).values()) >= sum(before.values()) + len(cases), what=what)
    diag.ros.spin_for(0.4)
    assert rejected(diag, what) - before == expected


def rejected_from(d: dict[str, str], what: str) -> Counter[str]:
    prefix = f"rejected_{what}_"
    return Counter({k[len(prefix) :]: int(v) for k, v in d.items() if k.startswith(prefix)})


def mid_pose(hand: Any) -> np.ndarray:
    return hand.lower_limits + 0.4 * (hand.upper_limits - hand.lower_limits)


def test_joint_states(server: tuple[Any, DiagWatch], ros_node: Any, hand: Any) -> None:
    from geometry_msgs.msg import PoseArray
    from sensor_msgs.msg import JointState

    proc, diag = server
    poses: list[float] = []
    ros_node.node.create_subscription(PoseArray, topics.FINGERTIP_POSES, lambda m: poses.append(time.monotonic()), 50)
    pub = matched_publisher(ros_node, JointState, topics.JOINT_STATES, STATE_QOS)
    cases = joint_cases(hand)
    before = rejected(diag, "joint_states")
    t0 = time.monotonic()
    publish_all(ros_node, pub, [c.msg for c in cases])
    wait_counted(diag, "joint_states", before, cases)
    assert not poses, f"{len(poses)} fingertip poses published for hostile joint states"
    assert int(diag.last()["joint_states_dropped"]) == len(cases)
    lines = proc.output().count("dropping joint state")
    assert 1 <= lines <= 1 + (time.monotonic() - t0) / 5.0, f"{lines} warnings: not throttled"
    TALLY.add("joint_states", len(cases))

    pub.publish(arrays_to_joint_state(mid_pose(hand)))
    assert ros_node.spin_until(lambda: len(poses) == 1, 10.0), "fk_server stopped serving joint_states"


def assert_throttled_log(proc: Any, prefix: str, t0: float) -> None:
    """The refusals of one service since ``t0`` left at least one warning, at most one per 5 s."""
    proc.wait_for_output(re.escape(prefix))
    lines = proc.output().count(prefix)
    assert 1 <= lines <= 1 + (time.monotonic() - t0) / 5.0, f"{lines} warnings {prefix!r}: not throttled"


def test_forward_kinematics(server: tuple[Any, DiagWatch], ros_node: Any, hand: Any) -> None:
    from hiro_interfaces.srv import ForwardKinematics

    proc, diag = server
    client = ros_node.node.create_client(ForwardKinematics, topics.FORWARD_KINEMATICS)
    cases = joint_cases(hand)
    before = rejected(diag, "fk")
    t0 = time.monotonic()
    for case in cases:
        res = ros_node.call(client, ForwardKinematics.Request(joint_state=case.msg))
        assert not res.success and res.message and not res.fingertip_poses, (case.label, res.message)
    wait_counted(diag, "fk", before, cases)
    assert_throttled_log(proc, "[fk_server.forward_kinematics]: refused:", t0)
    TALLY.add("forward_kinematics", len(cases))

    q = mid_pose(hand)
    res = ros_node.call(client, ForwardKinematics.Request(joint_state=arrays_to_joint_state(q)))
    assert res.success, res.message
    got = [[p.position.x, p.position.y, p.position.z] for p in res.fingertip_poses]
    np.testing.assert_allclose(got, forward_kinematics(hand, q).positions, atol=1e-12)


def point(xyz: Any) -> Any:
    from geometry_msgs.msg import Point

    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def ik_cases(hand: Any) -> list[Case]:
    from hiro_interfaces.srv import InverseKinematics

    tips = forward_kinematics(hand, mid_pose(hand)).positions
    tip = {n: tips[i] for i, n in enumerate(FINGER_NAMES)}
    req = InverseKinematics.Request

    @st.composite
    def one(draw: Any) -> Case:
        names = draw(st.lists(st.sampled_from(FINGER_NAMES), min_size=1, max_size=5, unique=True))
        targets = [point(tip[n]) for n in names]
        kind = draw(st.sampled_from(("non_finite", "unknown", "duplicate", "length", "frame", "seed")))
        frame, seed = "", None
        if kind == "non_finite":
            p = targets[draw(st.integers(0, len(targets) - 1))]
            setattr(p, draw(st.sampled_from("xyz")), draw(st.sampled_from(NON_FINITE)))
        elif kind == "unknown":
            names.append(draw(NAME_TEXT.filter(lambda s: s not in FINGER_NAMES)))
            targets.append(point(tip["index"]))
        elif kind == "duplicate":
            names.append(names[0])
            targets.append(targets[0])
        elif kind == "length":
            n = draw(st.integers(0, 8).filter(lambda n: n != len(names)))
            targets = (targets * 8)[:n]
        elif kind == "frame":
            frame = draw(NAME_TEXT.filter(lambda s: s not in ("", topics.PALM_FRAME)))
        else:
            seeds = joint_state_cases(hand.lower_limits, hand.upper_limits, subset_ok=False)
            seed = draw(seeds.filter(lambda c: len(c.msg.name) > 0)).msg
        r = req(finger_names=names, targets=targets, frame_id=frame)
        if seed is not None:
            r.seed = seed
        return Case(f"ik_{kind}", r, "refused")

    fixed = [
        Case("empty", req(), "refused"),
        Case("nan_target", req(finger_names=["index"], targets=[point([math.nan] * 3)]), "refused"),
        Case("inf_target", req(finger_names=["thumb"], targets=[point([math.inf, 0.0, -math.inf])]), "refused"),
        Case("targets_no_names", req(targets=[point(tip["ring"])]), "refused"),
        Case("seed_nan", req(finger_names=["index"], targets=[point(tip["index"])]), "refused"),
    ]
    fixed[-1].msg.seed = arrays_to_joint_state(np.full(15, math.nan))
    return fixed + draw_all(one())


def test_inverse_kinematics(server: tuple[Any, DiagWatch], ros_node: Any, hand: Any) -> None:
    from hiro_interfaces.srv import InverseKinematics

    proc, diag = server
    client = ros_node.node.create_client(InverseKinematics, topics.INVERSE_KINEMATICS)
    cases = ik_cases(hand)
    before = int(diag.last().get("ik_rejected", 0))
    t0 = time.monotonic()
    for case in cases:
        res = ros_node.call(client, case.msg)
        assert not res.success and res.message and not res.joint_state.name, (case.label, res.message)
    d = diag.wait(lambda d: int(d["ik_rejected"]) >= before + len(cases), what="IK refusals counted")
    diag.ros.spin_for(0.4)
    assert_throttled_log(proc, "[fk_server.inverse_kinematics]: refused:", t0)
    assert int(diag.last()["ik_rejected"]) == before + len(cases), d
    TALLY.add("inverse_kinematics", len(cases))

    tips = forward_kinematics(hand, mid_pose(hand)).positions
    res = ros_node.call(client, InverseKinematics.Request(finger_names=["index"], targets=[point(tips[1])]))
    assert res.success and list(res.reached) == [True], res.message
