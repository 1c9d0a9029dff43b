"""``set_mode``: switch the driver's (or the simulator's) mode from a shell, without ros2cli.

    ros2 run hiro_driver set_mode teach            # or: hiro set_mode teach
    ros2 run hiro_driver set_mode disarmed --service /left_hand/set_mode --timeout 5

Calls ``set_mode`` (hiro_interfaces/srv/SetMode) once and prints the answer.  Exit code 0 when
the mode was set, 1 when the node refused it, 2 when no node answered in time.  The same as
``ros2 service call set_mode hiro_interfaces/srv/SetMode "{mode: 1}"``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from hiro_interfaces.srv import SetMode
from hiro_msgs_py import topics

MODES: dict[str, int] = {
    "disarmed": SetMode.Request.MODE_DISARMED,
    "teach": SetMode.Request.MODE_TEACH,
    "position": SetMode.Request.MODE_POSITION,
    "pwm": SetMode.Request.MODE_PWM,
}
NAMES: dict[int, str] = {v: k for k, v in MODES.items()}


def main(argv: Sequence[str] | None = None) -> int:
    from rclpy.node import Node
    from rclpy.utilities import remove_ros_args

    from hiro_msgs_py.node_utils import ServiceCall, ServiceCallError, run_node

    args_in = list(sys.argv if argv is None else ["set_mode", *argv])
    parser = argparse.ArgumentParser(
        prog="set_mode", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("mode", choices=sorted(MODES, key=MODES.__getitem__))
    parser.add_argument("--service", default=topics.SET_MODE, help="service name (default: %(default)s)")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the node")
    args = parser.parse_args(remove_ros_args(args_in)[1:])

    def call(node: Node) -> int:
        """The job: wait for the service, send the request once (POSITION re-holds the hand)."""
        client = node.create_client(SetMode, args.service)
        deadline = time.monotonic() + args.timeout
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                print(
                    f"set_mode: no node serves {node.resolve_service_name(args.service)} "
                    f"(is the driver or sim running, on this ROS_DOMAIN_ID?)",
                    file=sys.stderr,
                )
                return 2
            time.sleep(0.05)
        try:
            response = ServiceCall(
                client,
                SetMode.Request(mode=MODES[args.mode]),
                idempotent=False,
                timeout_s=max(0.1, deadline - time.monotonic()),
            ).wait()
        except ServiceCallError:
            print("set_mode: the node did not answer in time", file=sys.stderr)
            return 2
        mode = NAMES.get(response.mode, str(response.mode))
        print(
            f"set_mode: {'ok' if response.success else 'refused'}: mode now {mode}"
            f"{': ' + response.message if response.message else ''}"
        )
        return 0 if response.success else 1

    return run_node(lambda: Node("set_mode_cli"), args_in, job=call)


if __name__ == "__main__":
    sys.exit(main())
