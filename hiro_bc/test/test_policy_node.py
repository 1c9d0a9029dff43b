"""The installed ``policy`` executable over real DDS: images in, joint_step out, diagnostics,
staleness, non-finite output, and refusal of a checkpoint with other preprocessing."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from hiro_bc import preprocessing
from hiro_bc.synthetic import STEP_PATTERN, pattern_checkpoint, synthetic_image

pytestmark = pytest.mark.e2e

PATTERN = list(STEP_PATTERN)


class Harness:
    """Publishes images, collects joint_step and /diagnostics on the test's node."""

    def __init__(self, ros_node) -> None:  # noqa: ANN001
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import Image

        from hiro_interfaces.msg import JointStep
        from hiro_msgs_py import topics
        from hiro_msgs_py.qos import COMMAND_QOS, DIAGNOSTICS_QOS, IMAGE_QOS, to_rclpy

        self.ros = ros_node
        node = ros_node.node
        self.steps: list = []
        self.diagnostics: list = []
        node.create_subscription(JointStep, topics.JOINT_STEP, self.steps.append, to_rclpy(COMMAND_QOS))
        node.create_subscription(
            DiagnosticArray,
            topics.DIAGNOSTICS,
            lambda m: self.diagnostics.extend(s for s in m.status if "behaviour-cloning" in s.name),
            to_rclpy(DIAGNOSTICS_QOS),
        )
        self.pub = node.create_publisher(Image, topics.CAMERA_IMAGE, to_rclpy(IMAGE_QOS))

    def stream(self, seconds: float, rate_hz: float = 15.0, stamp_offset_s: float = 0.0) -> int:
        from hiro_msgs_py.conversions import array_to_image

        img = synthetic_image(0.7)
        sent = 0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            now = self.ros.node.get_clock().now().nanoseconds
            self.pub.publish(
                array_to_image(img, stamp_ns=now - int(stamp_offset_s * 1e9), frame_id="hiro_camera_optical")
            )
            sent += 1
            self.ros.spin_for(1.0 / rate_hz)
        return sent

    def values(self, status) -> dict[str, str]:  # noqa: ANN001
        return {kv.key: kv.value for kv in status.values}


def start_policy(start_exe, ros_node, ckpt: Path, *params: str):  # noqa: ANN001, ANN201
    """The installed policy node on ``ckpt`` with ``-p`` ``params``, and a Harness whose
    image publisher it has matched: (process, harness)."""
    args = ["--ros-args", "-p", f"checkpoint:={ckpt}"]
    for param in params:
        args += ["-p", param]
    proc = start_exe("hiro_bc", "policy", args, ready="policy ready", timeout=60)
    h = Harness(ros_node)
    assert ros_node.spin_until(lambda: h.pub.get_subscription_count() > 0, 20), "policy did not match the images"
    return proc, h


def test_policy_publishes_steps_from_images(tmp_path: Path, start_exe, ros_node) -> None:
    ckpt = pattern_checkpoint(tmp_path / "pattern.pt")
    proc, h = start_policy(start_exe, ros_node, ckpt, "stale_timeout_s:=0.4", "diagnostics_period_s:=0.3")
    sent = h.stream(3.0)
    assert ros_node.spin_until(lambda: len(h.steps) >= 0.5 * sent, 5), (len(h.steps), sent, proc.output()[-2000:])
    msg = h.steps[-1]
    from hiro_msgs_py.conversions import joint_step_to_array
    from hiro_msgs_py.joints import JOINT_NAMES

    assert list(msg.name) == list(JOINT_NAMES) and joint_step_to_array(msg).tolist() == PATTERN
    assert msg.header.frame_id == "hiro_camera_optical" and msg.header.stamp.sec > 0
    running = [s for s in h.diagnostics if h.values(s)["state"] == "running"]
    assert running, [s.message for s in h.diagnostics]
    v = h.values(running[-1])
    assert float(v["latency_p99_ms"]) >= float(v["latency_p50_ms"]) > 0
    assert int(v["steps_published"]) > 0
    # images stop: the node says it is stale; every step it published (its own count) arrived
    h.diagnostics.clear()
    assert ros_node.spin_until(lambda: any(h.values(s)["state"] == "stale" for s in h.diagnostics), 5)
    stale = next(s for s in h.diagnostics if h.values(s)["state"] == "stale")
    count = int(h.values(stale)["steps_published"])
    assert ros_node.spin_until(lambda: len(h.steps) >= count, 5) and len(h.steps) == count
    assert "no camera image for" in proc.wait_for_output(r"stale: no camera image for [\d.]+ s").group(0)
    # images stamped too long ago are not acted upon either
    h.stream(1.0, stamp_offset_s=2.0)
    proc.wait_for_output(r"image stamped [\d.]+ s ago")
    # fresh images again: publishing resumes, and every step since the stale report is one of
    # a fresh image (none for the old-stamped ones, none while stale)
    fresh_ns = ros_node.node.get_clock().now().nanoseconds
    h.stream(1.0)
    assert ros_node.spin_until(lambda: len(h.steps) > count, 5)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in h.steps[count:]]
    assert min(stamps) >= fresh_ns, (min(stamps), fresh_ns)


def test_threshold_parameter(tmp_path: Path, start_exe, ros_node) -> None:
    ckpt = pattern_checkpoint(tmp_path / "pattern.pt")  # probabilities sigmoid(+-4) = 0.982 / 0.018
    _, h = start_policy(start_exe, ros_node, ckpt, "threshold:=0.99", "num_threads:=2")
    h.stream(1.0)
    assert ros_node.spin_until(lambda: len(h.steps) > 0, 5)
    from hiro_msgs_py.conversions import joint_step_to_array

    assert not any(joint_step_to_array(m).any() for m in h.steps)


def test_non_finite_output_stops_publishing(tmp_path: Path, start_exe, ros_node) -> None:
    ckpt = pattern_checkpoint(tmp_path / "overflow.pt", overflow=True)
    proc, h = start_policy(start_exe, ros_node, ckpt, "diagnostics_period_s:=0.3")
    sent = h.stream(1.5)
    proc.wait_for_output(r"fault: network output is not finite")
    # a fault report after the images stopped: the node's own count says it published nothing
    h.diagnostics.clear()
    assert ros_node.spin_until(lambda: any(h.values(s)["state"] == "fault" for s in h.diagnostics), 5)
    fault = next(s for s in h.diagnostics if h.values(s)["state"] == "fault")
    assert fault.level == b"\x02" and "not finite" in fault.message
    v = h.values(fault)
    assert 0 < int(v["images_received"]) <= sent and v["steps_published"] == "0", v
    assert h.steps == []


def test_other_preprocessing_refuses_to_start(tmp_path: Path, start_exe) -> None:
    other = {**preprocessing.PREPROCESSING, "blur_ksize": 5}
    ckpt = pattern_checkpoint(tmp_path / "blur5.pt", preprocessing=other)
    proc = start_exe("hiro_bc", "policy", ["--ros-args", "-p", f"checkpoint:={ckpt}"])
    assert proc.popen.wait(60) == 1
    assert "blur_ksize: checkpoint 5 != code 3" in proc.output()
