"""The hand camera's ``sensor_msgs/CameraInfo``: pinhole intrinsics from the model's field of view."""

from __future__ import annotations

import math

from sensor_msgs.msg import CameraInfo

from hiro_msgs_py import topics


def camera_info(height: int, width: int, fovy_deg: float) -> CameraInfo:
    """Pinhole intrinsics of the hand camera (square pixels, no distortion)."""
    fy = (height / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    msg = CameraInfo()
    msg.height, msg.width = height, width
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = [fy, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [fy, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    msg.header.frame_id = topics.CAMERA_FRAME
    return msg
