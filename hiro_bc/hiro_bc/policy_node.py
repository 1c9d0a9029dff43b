"""``ros2 run hiro_bc policy``: camera images in, the CNN's 15 joint steps out (binary +1/0, or
ternary -1/0/+1 with ``JointStep.direction``; ``action_mode`` fixes which checkpoints start).

Subscribes ``camera/image_raw`` (sensor_msgs/Image rgb8/bgr8, sensor-data QoS) and publishes one
``joint_step`` (hiro_interfaces/JointStep, stamped with the image's stamp) per processed image,
so at the camera rate.  Inference runs in a worker thread on the newest image (older pending
images are dropped and counted), so the executor never blocks.  It stops publishing, and logs
why, when

* images go stale: none received for ``stale_timeout_s``, or the image's stamp is older than
  that on this node's clock (resumes by itself when fresh images come again);
* the network's output is not finite (latched until the node is restarted);
* the checkpoint's preprocessing does not match this code's (the node refuses to start).

``/diagnostics`` carries the state, the reason, and preprocessing+inference latency p50/p99/max.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Image

from hiro_bc.errors import PolicyOutputError
from hiro_bc.policy_core import BcPolicy, LatencyWindow, describe
from hiro_interfaces.msg import JointStep
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import array_to_joint_step, diagnostic_array, image_to_array, stamp_to_ns
from hiro_msgs_py.errors import HiroError
from hiro_msgs_py.node_utils import create_publisher, create_subscription, declare_config, run_node
from hiro_msgs_py.qos import COMMAND_QOS, DIAGNOSTICS_QOS, IMAGE_QOS
from hiro_msgs_py.validation import require_positive_fields


@dataclass(frozen=True)
class PolicyNodeConfig:
    checkpoint: str = ""
    threshold: float = 0.5
    num_threads: int = 1
    device: str = "cpu"
    action_mode: str = ""  # "binary" / "ternary": refuse a checkpoint of the other mode; "": either
    stale_timeout_s: float = 0.5
    diagnostics_period_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.checkpoint:
            raise ValueError("parameter 'checkpoint' is required (-p checkpoint:=/path/best.pt)")
        if not 0.0 < self.threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {self.threshold}")
        if self.num_threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {self.num_threads}")
        if self.device not in ("cpu", "cuda"):
            raise ValueError(f"device must be 'cpu' or 'cuda', got {self.device!r}")
        if self.action_mode not in ("", "binary", "ternary"):
            raise ValueError(f"action_mode must be '', 'binary' or 'ternary', got {self.action_mode!r}")
        require_positive_fields(self, ("stale_timeout_s", "diagnostics_period_s"))


class PolicyNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("policy", **kwargs)
        self.cfg = declare_config(self, PolicyNodeConfig, "hiro_bc", "policy.yaml")
        self.policy = BcPolicy(
            self.cfg.checkpoint,
            threshold=self.cfg.threshold,
            device=self.cfg.device,
            threads=self.cfg.num_threads,
            action_mode=self.cfg.action_mode,
        )
        self._lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._pending: tuple[Image, int] | None = None
        self._last_receipt_ns: int | None = None
        self._state = "waiting"  # waiting | running | stale | fault
        self._cause = "no_image"
        self._reason = "no image received yet"
        self._received = self._published = self._dropped = self._refused = 0
        self._latency = LatencyWindow()
        self._step_pub = create_publisher(self, JointStep, topics.JOINT_STEP, COMMAND_QOS)
        self._diag_pub = create_publisher(self, DiagnosticArray, topics.DIAGNOSTICS, DIAGNOSTICS_QOS)
        create_subscription(self, Image, topics.CAMERA_IMAGE, self._on_image, IMAGE_QOS)
        self.create_timer(min(0.1, self.cfg.stale_timeout_s / 2), self._check_stale)
        self.create_timer(self.cfg.diagnostics_period_s, self._publish_diagnostics)
        self._worker = threading.Thread(target=self._work, name="policy-inference", daemon=True)
        self._worker.start()
        self.get_logger().info(
            f"policy ready: {describe(self.policy.checkpoint)}, threshold "
            f"{self.cfg.threshold}, {self.cfg.num_threads} thread(s)"
        )

    # -- executor callbacks (never block) --------------------------------------------------
    def _on_image(self, msg: Image) -> None:
        now = self.get_clock().now().nanoseconds
        with self._lock:
            if self._pending is not None:
                self._dropped += 1
            self._pending = (msg, now)
            self._received += 1
            self._last_receipt_ns = now
        self._wake.set()

    def _check_stale(self) -> None:
        with self._lock:
            last = self._last_receipt_ns
        if last is None or self._state in ("fault", "waiting"):
            return
        age = (self.get_clock().now().nanoseconds - last) * 1e-9
        if age > self.cfg.stale_timeout_s:
            self._set_state(
                "stale",
                "no_image",
                f"no camera image for {age:.2f} s (> stale_timeout_s {self.cfg.stale_timeout_s}): not publishing",
            )

    def _publish_diagnostics(self) -> None:
        level = {
            "running": DiagnosticStatus.OK,
            "waiting": DiagnosticStatus.WARN,
            "stale": DiagnosticStatus.WARN,
            "fault": DiagnosticStatus.ERROR,
        }[self._state]
        values = {
            "state": self._state,
            "latency_p50_ms": f"{self._latency.percentile(50):.3f}",
            "latency_p99_ms": f"{self._latency.percentile(99):.3f}",
            "latency_max_ms": f"{self._latency.percentile(100):.3f}",
            "latency_samples": str(len(self._latency)),
            "images_received": str(self._received),
            "steps_published": str(self._published),
            "images_dropped": str(self._dropped),
            "images_refused": str(self._refused),
            "threshold": str(self.cfg.threshold),
            "checkpoint": self.cfg.checkpoint,
            "dataset_fingerprint": str(self.policy.meta["dataset_fingerprint"]),
        }
        self._diag_pub.publish(
            diagnostic_array(
                f"{self.get_name()}: behaviour-cloning policy",
                level,
                self._reason,
                values,
                self.get_clock().now().to_msg(),
                hardware_id="hiro_hand",
            )
        )

    # -- worker thread ---------------------------------------------------------------------
    def _set_state(self, state: str, cause: str, reason: str) -> None:
        """Record the state; log once per change of (state, cause).  Called from both threads."""
        with self._state_lock:
            changed = (state, cause) != (self._state, self._cause)
            self._state, self._cause, self._reason = state, cause, reason
        if not changed:
            return
        # rclpy forbids one call site logging at several severities: one call per severity
        text = f"{state}: {reason}"
        if state == "fault":
            self.get_logger().error(text)
        elif state == "stale":
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _work(self) -> None:
        while not self._stop.is_set():
            if not self._wake.wait(0.1):
                continue
            self._wake.clear()
            with self._lock:
                item, self._pending = self._pending, None
            if item is not None and self._state != "fault":
                self._process(*item)

    def _process(self, msg: Image, receipt_ns: int) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now_ns = self.get_clock().now().nanoseconds
        age_s = (now_ns - stamp_ns) * 1e-9 if stamp_ns > 0 else (now_ns - receipt_ns) * 1e-9
        if age_s > self.cfg.stale_timeout_s:
            self._refused += 1
            self._set_state(
                "stale",
                "old_stamp",
                f"image stamped {age_s:.2f} s ago (> stale_timeout_s {self.cfg.stale_timeout_s}): not publishing",
            )
            return
        try:
            rgb = image_to_array(msg)
            if msg.encoding == "bgr8":
                rgb = rgb[:, :, ::-1]
            elif msg.encoding != "rgb8":
                raise HiroError(f"encoding {msg.encoding!r} is not rgb8/bgr8")
            out = self.policy.infer(rgb)
        except PolicyOutputError as err:
            self._set_state("fault", "non_finite", f"{err}; stopped publishing until restarted")
            return
        except HiroError as err:
            self._refused += 1
            self.get_logger().error(f"camera image refused: {err}", throttle_duration_sec=5.0)
            return
        self._latency.add(out.latency_ms)
        self._step_pub.publish(array_to_joint_step(out.steps, stamp_ns=stamp_ns, frame_id=msg.header.frame_id))
        self._published += 1
        self._set_state("running", "ok", "publishing joint_step")

    def destroy_node(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._worker.is_alive():
            self._worker.join(timeout=2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(PolicyNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
