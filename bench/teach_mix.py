"""The demo message mix of ``bench_teach.py``: topics, rates and messages (imports rclpy messages).

The rates are those of the demo: 30 Hz 160x320 rgb8 images + camera_info, 200 Hz joint
states, 100 Hz joint commands, 15 Hz joint steps, 50 Hz rail state, 1 Hz diagnostics.
"""

from __future__ import annotations

import time

import numpy as np

RATES = {  # topic -> (type, Hz)
    "/camera/image_raw": ("sensor_msgs/msg/Image", 30.0),
    "/camera/camera_info": ("sensor_msgs/msg/CameraInfo", 30.0),
    "/joint_states": ("sensor_msgs/msg/JointState", 200.0),
    "/joint_command": ("sensor_msgs/msg/JointState", 100.0),
    "/joint_step": ("hiro_interfaces/msg/JointStep", 15.0),
    "/rail/state": ("sensor_msgs/msg/JointState", 50.0),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", 1.0),
}


# ---------------------------------------------------------------------------------------------
# Message mix (rclpy messages; CDR bytes via rclpy.serialization).


def make_msg(topic: str, i: int, stamp_ns: int):  # noqa: ANN201
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import CameraInfo

    from hiro_msgs_py.conversions import array_to_image, array_to_joint_step, arrays_to_joint_state, ns_to_stamp

    if topic == "/camera/image_raw":
        return array_to_image(_FRAMES[i % len(_FRAMES)], stamp_ns=stamp_ns)
    if topic == "/camera/camera_info":
        msg = CameraInfo(height=160, width=320)
        msg.header.stamp = ns_to_stamp(stamp_ns)
        return msg
    if topic in ("/joint_states", "/joint_command"):
        q = np.sin(np.arange(15) + i * 0.01)
        return arrays_to_joint_state(q, q * 0.1, q * 0.01, stamp_ns=stamp_ns)
    if topic == "/joint_step":
        return array_to_joint_step((np.arange(15) + i) % 3 == 0, stamp_ns=stamp_ns)
    if topic == "/rail/state":
        from sensor_msgs.msg import JointState

        msg = JointState(name=["rail"], position=[0.1 * i % 1.0])
        msg.header.stamp = ns_to_stamp(stamp_ns)
        return msg
    msg = DiagnosticArray(status=[DiagnosticStatus(name="hiro", message="ok")])
    msg.header.stamp = ns_to_stamp(stamp_ns)
    return msg


_FRAMES = [np.random.default_rng(k).integers(0, 255, (160, 320, 3), dtype=np.uint8) for k in range(4)]


def demo_mix(seconds: float) -> list[tuple[str, int, bytes]]:
    """(topic, log_time_ns, CDR) in time order for ``seconds`` of the demo mix."""
    from rclpy.serialization import serialize_message

    t0 = time.time_ns()
    items = []
    for topic, (_, hz) in RATES.items():
        n = max(1, int(seconds * hz))
        cache: dict[int, bytes] = {}
        for i in range(n):
            t = t0 + int(i * 1e9 / hz)
            key = i % 4 if topic == "/camera/image_raw" else i % 50
            if key not in cache:
                cache[key] = serialize_message(make_msg(topic, i, t))
            items.append((topic, t, cache[key]))
    items.sort(key=lambda x: x[1])
    return items


def is_bench_diagnostics(data: bytes) -> bool:
    """True for the bench publisher's DiagnosticArray (status "hiro"), not the recorder's own."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    msg = deserialize_message(data, DiagnosticArray)
    return bool(msg.status) and msg.status[0].name == "hiro"
