"""Hostile input over DDS to the installed ``policy``: its only subscription, ``camera/image_raw``
(best effort), with a checkpoint whose network steps every MCP roll whatever the image
(``hiro_bc.synthetic.pattern_checkpoint``), so any frame it acted on would show.

Fixed and Hypothesis-drawn images, each with one defect: an encoding that is not rgb8/bgr8
(real ROS ones, any text), height/width/step that disagree with each other or with the
data's length, empty data, an empty message, and stamps at zero/now/in the future on all of
them; besides, well-formed frames stamped long ago.  Each is sent alone and must be refused:
``images_refused`` in ``/diagnostics`` grows by one (a frame lost on the best-effort way is
sent again), no ``joint_step`` is published (the topic and ``steps_published``), the format
refusals are logged throttled and the old stamps once; a valid frame right after is answered
by a ``joint_step`` with its stamp.  ``pytest -s`` prints the cases tried.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from hiro_bc.synthetic import STEP_PATTERN, pattern_checkpoint, synthetic_image
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import array_to_image, joint_step_to_array, stamp_to_ns
from hiro_msgs_py.qos import COMMAND_QOS, IMAGE_QOS

from .cases import CAMERA_H, CAMERA_W, Case, Tally, draw_all, fixed_image_cases, image, image_cases
from .rigs import DiagWatch, matched_publisher

pytestmark = pytest.mark.e2e

TALLY = Tally("policy")
STALE_S = 86_400.0
"""``stale_timeout_s``: a day, so that the cases' ``now`` stamps stay fresh while they are sent
and only the old-stamp cases are refused for their age."""
DAY_NS = 86_400 * 10**9


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


class PolicyRig:
    """``policy`` on a pattern checkpoint, its joint_step and /diagnostics, an image publisher."""

    def __init__(self, proc: Any, ros: Any) -> None:
        from sensor_msgs.msg import Image

        from hiro_interfaces.msg import JointStep
        from hiro_msgs_py.qos import to_rclpy

        self.proc, self.ros = proc, ros
        self.steps: list[Any] = []
        ros.node.create_subscription(JointStep, topics.JOINT_STEP, self.steps.append, to_rclpy(COMMAND_QOS))
        self.diag = DiagWatch(ros, "policy: behaviour-cloning policy").attach()
        self.pub = matched_publisher(ros, Image, topics.CAMERA_IMAGE, IMAGE_QOS)
        if not ros.spin_until(lambda: bool(self.diag.history), 15.0):
            pytest.fail(f"no /diagnostics from the policy; output:\n{proc.tail()}")

    def counts(self, fresh: bool = False) -> dict[str, int]:
        """The counters of the last report (``fresh``: of the next one)."""
        if fresh:
            self.diag.wait(lambda d: True, what="a report")
        keys = ("images_received", "images_refused", "images_dropped", "steps_published")
        return {k: self.diag.count(k) for k in keys}

    def grew(self, key: str, before: dict[str, int], timeout: float) -> bool:
        return bool(self.ros.spin_until(lambda: self.counts()[key] > before[key], timeout))

    def refuse_each(self, cases: list[Case]) -> None:
        """Send the cases one at a time; each must be received and refused, none answered."""
        for case in cases:
            before = self.counts(fresh=True)
            for _ in range(3):  # best effort: a frame lost on the way is sent again
                self.pub.publish(case.msg)
                if self.grew("images_received", before, 3.0):
                    break
            else:
                pytest.fail(f"{case.label}: never received; output:\n{self.proc.tail()}")
            ok = self.grew("images_refused", before, 5.0)
            after = self.counts(fresh=True)
            assert ok and after["steps_published"] == before["steps_published"], (case.label, before, after)
        assert not self.steps, f"{len(self.steps)} joint_step published for hostile frames"


@pytest.fixture(scope="module")
def policy(module_start_exe: Any, module_ros_node: Any, tmp_path_factory: pytest.TempPathFactory) -> PolicyRig:
    ckpt = pattern_checkpoint(tmp_path_factory.mktemp("policy") / "pattern.pt")
    params = [f"checkpoint:={ckpt}", f"stale_timeout_s:={STALE_S}", "diagnostics_period_s:=0.1"]
    proc = module_start_exe(
        "hiro_bc", "policy", ["--ros-args", *[a for p in params for a in ("-p", p)]], ready="policy ready", timeout=90
    )
    return PolicyRig(proc, module_ros_node)


def assert_serves(policy: PolicyRig, encoding: str = "rgb8") -> None:
    """A valid frame (stamped now) is answered by the pattern, stamped with the frame's stamp."""
    rgb = synthetic_image(0.7)
    frame = array_to_image(rgb if encoding == "rgb8" else rgb[:, :, ::-1], encoding, stamp_ns=time.time_ns())
    n = len(policy.steps)
    for _ in range(3):  # best effort
        policy.pub.publish(frame)
        if policy.ros.spin_until(lambda: len(policy.steps) > n, 5.0):
            break
    else:
        pytest.fail(f"no joint_step for a valid {encoding} frame: the policy stopped serving\n{policy.proc.tail()}")
    msg = policy.steps[-1]
    assert stamp_to_ns(msg.header.stamp) == stamp_to_ns(frame.header.stamp)
    assert joint_step_to_array(msg).tolist() == list(STEP_PATTERN)
    policy.steps.clear()


def test_malformed_images(policy: PolicyRig) -> None:
    cases = fixed_image_cases() + draw_all(image_cases())
    t0 = time.monotonic()
    policy.refuse_each(cases)
    lines = policy.proc.output().count("camera image refused")
    assert 1 <= lines <= 1 + (time.monotonic() - t0) / 5.0, f"{lines} refusal lines: not throttled"
    TALLY.add("camera/image_raw malformed", len(cases))
    assert_serves(policy)
    assert_serves(policy, "bgr8")


def test_old_stamps(policy: PolicyRig) -> None:
    """Well-formed frames stamped before ``stale_timeout_s`` are not acted upon (logged once)."""
    from builtin_interfaces.msg import Time

    now = time.time_ns()
    ages = {"1970": now - 10**9, "2_days": 2 * DAY_NS, "400_days": 400 * DAY_NS, "stale_by_1s": DAY_NS + 10**9}
    cases = []
    for label, age in ages.items():
        msg = image(CAMERA_H, CAMERA_W, 3 * CAMERA_W, array_to_image(synthetic_image(0.5)).data)
        msg.header.stamp = Time(sec=(now - age) // 10**9, nanosec=0)
        cases.append(Case(f"old_{label}", msg, "old_stamp"))
    policy.refuse_each(cases)
    assert policy.proc.output().count("stale: image stamped") == 1
    TALLY.add("camera/image_raw old stamp", len(cases))
    assert_serves(policy)
