"""Message <-> numpy conversions (imports message packages, not rclpy itself).

* ``sensor_msgs/JointState`` <-> ``(15,)`` arrays in canonical order;
* ``sensor_msgs/Image`` <-> image arrays (no cv_bridge);
* ``hiro_interfaces/JointStep`` <-> ``(15,)`` signed step arrays (-1, 0, +1; bool for the
  binary mode).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import Image, JointState

from hiro_interfaces.msg import JointStep
from hiro_msgs_py import image_codec
from hiro_msgs_py.errors import JointValueError
from hiro_msgs_py.joint_order import canonical_indices, require_shape, to_canonical
from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS


@dataclass(frozen=True)
class JointArrays:
    """A JointState in canonical order: ``(15,)`` float64 arrays, NaN where not given.

    ``present`` marks the joints the message named.  ``velocity``/``effort`` are None when
    the message carried none.
    """

    position: np.ndarray
    velocity: np.ndarray | None
    effort: np.ndarray | None
    present: np.ndarray
    stamp_ns: int


def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def diagnostic_array(
    name: str, level: int | bytes, message: str, values: Mapping[str, object], stamp: Time, hardware_id: str = ""
) -> DiagnosticArray:
    """One ``/diagnostics`` message holding one status.  ``level``: DiagnosticStatus.OK, WARN,
    ERROR or STALE (the bytes constants) or the same as an int 0..3; ``values`` become
    key/value strings in their order."""
    status = DiagnosticStatus(
        level=level if isinstance(level, bytes) else bytes([int(level)]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


def joint_state_to_arrays(msg: JointState, *, allow_subset: bool = False) -> JointArrays:
    """Read a JointState into canonical order.

    Raises JointNameError for unknown or duplicated names (and missing ones unless
    ``allow_subset``), JointValueError when a field's length does not match the names.
    Empty velocity/effort fields are allowed (REP: "may be empty").
    """
    names = list(msg.name)
    position, present = to_canonical(names, msg.position, allow_subset=allow_subset)
    velocity = effort = None
    if len(msg.velocity):
        velocity, _ = to_canonical(names, msg.velocity, allow_subset=allow_subset, field="velocity")
    if len(msg.effort):
        effort, _ = to_canonical(names, msg.effort, allow_subset=allow_subset, field="effort")
    return JointArrays(position, velocity, effort, present, stamp_to_ns(msg.header.stamp))


def joint_positions(msg: JointState) -> np.ndarray:
    """The ``(15,)`` positions of a complete JointState, canonical order, radians."""
    return joint_state_to_arrays(msg).position


def arrays_to_joint_state(
    position: npt.ArrayLike,
    velocity: npt.ArrayLike | None = None,
    effort: npt.ArrayLike | None = None,
    *,
    stamp_ns: int = 0,
    frame_id: str = "",
) -> JointState:
    """Build a JointState of all 15 joints in canonical order."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.name = list(JOINT_NAMES)
    msg.position = require_shape(position, field="position").tolist()
    if velocity is not None:
        msg.velocity = require_shape(velocity, field="velocity").tolist()
    if effort is not None:
        msg.effort = require_shape(effort, field="effort").tolist()
    return msg


def joint_step_to_signed(msg: JointStep) -> np.ndarray:
    """A complete JointStep -> ``(15,)`` int8 in canonical order: +1 raise, -1 lower, 0 hold.

    An empty ``direction`` is the binary mode (every true step is +1); otherwise it must be
    parallel to ``name`` with values +1 or -1 (JointValueError names what is wrong)."""
    if len(msg.step) != len(msg.name):
        raise JointValueError(f"JointStep has {len(msg.step)} steps for {len(msg.name)} names")
    direction = np.asarray(msg.direction, dtype=np.int8)
    if len(direction) and len(direction) != len(msg.name):
        raise JointValueError(f"JointStep has {len(direction)} directions for {len(msg.name)} names")
    if len(direction) and not np.isin(direction, (1, -1)).all():
        raise JointValueError(f"JointStep directions must be +1 or -1, got {direction.tolist()}")
    idx = canonical_indices(list(msg.name))
    signed = np.asarray(msg.step, dtype=bool).astype(np.int8)
    if len(direction):
        signed = signed * direction
    out = np.zeros(NUM_JOINTS, dtype=np.int8)
    out[idx] = signed
    return out


def joint_step_to_array(msg: JointStep) -> np.ndarray:
    """A complete JointStep -> ``(15,)`` bool array in canonical order: which joints step
    (either direction; ``joint_step_to_signed`` gives the direction)."""
    moves: np.ndarray = joint_step_to_signed(msg) != 0
    return moves


def array_to_joint_step(steps: npt.ArrayLike, *, stamp_ns: int = 0, frame_id: str = "") -> JointStep:
    """``(15,)`` bool, 0/1 or -1/0/+1 array -> JointStep with all names in canonical order.

    Without a -1 the message is the binary mode's (``direction`` empty), so a binary policy
    publishes exactly what it published before directions existed."""
    arr = np.asarray(steps)
    if arr.shape != (NUM_JOINTS,):
        raise JointValueError(f"joint step must have shape ({NUM_JOINTS},), got {arr.shape}")
    if not np.isin(arr, (-1, 0, 1)).all():
        raise JointValueError(f"joint steps must be -1/0/+1 (0/1 or bool: binary), got {arr.tolist()}")
    signed = arr.astype(np.int8)
    msg = JointStep()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.name = list(JOINT_NAMES)
    msg.step = [bool(v) for v in signed]
    if (signed < 0).any():
        msg.direction = [int(v) for v in np.where(signed < 0, -1, 1)]
    return msg


def image_to_array(msg: Image) -> np.ndarray:
    """sensor_msgs/Image -> ``(H, W, 3)`` or ``(H, W)`` uint8 view (rgb8, bgr8, mono8)."""
    return image_codec.decode(
        bytes(msg.data) if not isinstance(msg.data, (bytes, bytearray, memoryview)) else msg.data,
        int(msg.height),
        int(msg.width),
        msg.encoding,
        int(msg.step),
        is_bigendian=int(msg.is_bigendian),
    )


def array_to_image(image: np.ndarray, encoding: str = "rgb8", *, stamp_ns: int = 0, frame_id: str = "") -> Image:
    """Image array -> sensor_msgs/Image.  Assigns ``bytes`` (fast; a numpy array is ~1000x slower)."""
    data, height, width, step = image_codec.encode(image, encoding)
    msg = Image()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.height, msg.width, msg.step = height, width, step
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.data = data
    return msg
