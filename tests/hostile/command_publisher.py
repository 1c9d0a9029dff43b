"""A stand-in for the policy as its own process: publishes ``joint_command`` targets at 50 Hz.

    python -m tests.hostile.command_publisher index_pip=0.8 [middle_pip=0.5 ...]

Prints ``MATCHED`` once the driver's subscription matched, then publishes until killed; exits
2 when nothing matched within 20 s.  Inherits the parent's ROS domain (it reserves none).
"""

from __future__ import annotations

import sys
import time


def main(argv: list[str]) -> int:
    import rclpy
    from sensor_msgs.msg import JointState

    from hiro_msgs_py import topics
    from hiro_msgs_py.qos import COMMAND_QOS, to_rclpy

    targets = {k: float(v) for k, v in (a.split("=", 1) for a in argv)}
    rclpy.init()
    node = rclpy.create_node("hostile_command_publisher")
    pub = node.create_publisher(JointState, topics.JOINT_COMMAND, to_rclpy(COMMAND_QOS))
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print("NOT MATCHED within 20 s", flush=True)
            return 2
        time.sleep(0.02)
    print("MATCHED", flush=True)
    msg = JointState(name=list(targets), position=list(targets.values()))
    while True:
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        time.sleep(0.02)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
