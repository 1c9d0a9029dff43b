"""Message conversions: JointState, JointStep and Image, including bad inputs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sensor_msgs.msg import Image, JointState

from hiro_msgs_py import conversions, image_codec
from hiro_msgs_py.errors import ImageFormatError, JointNameError, JointValueError
from hiro_msgs_py.joints import JOINT_NAMES


def test_joint_state_round_trip_with_stamp():
    pos = np.linspace(-0.5, 1.2, 15)
    vel = np.arange(15.0)
    msg = conversions.arrays_to_joint_state(pos, vel, stamp_ns=1_700_000_000_123_456_789, frame_id="x")
    back = conversions.joint_state_to_arrays(msg)
    np.testing.assert_array_equal(back.position, pos)
    np.testing.assert_array_equal(back.velocity, vel)
    assert back.effort is None
    assert back.stamp_ns == 1_700_000_000_123_456_789
    assert msg.header.stamp.sec == 1_700_000_000 and msg.header.stamp.nanosec == 123_456_789


def test_joint_state_in_foreign_order():
    msg = JointState()
    msg.name = list(reversed(JOINT_NAMES))
    msg.position = [float(i) for i in reversed(range(15))]
    np.testing.assert_array_equal(conversions.joint_positions(msg), np.arange(15.0))


def test_joint_state_rejects_bad_messages():
    msg = JointState()
    msg.name = ["index_pip", "bogus"]
    msg.position = [0.0, 0.0]
    with pytest.raises(JointNameError, match="bogus"):
        conversions.joint_state_to_arrays(msg, allow_subset=True)
    msg.name = list(JOINT_NAMES)
    msg.position = [0.0] * 15
    msg.velocity = [0.0] * 3
    with pytest.raises(JointValueError, match="velocity has 3 values"):
        conversions.joint_state_to_arrays(msg)
    with pytest.raises(JointValueError, match="shape"):
        conversions.arrays_to_joint_state(np.zeros(3))


def test_joint_step_round_trip_and_bad_values():
    steps = np.zeros(15, dtype=bool)
    steps[[2, 7, 14]] = True
    msg = conversions.array_to_joint_step(steps, stamp_ns=5)
    np.testing.assert_array_equal(conversions.joint_step_to_array(msg), steps)
    with pytest.raises(JointValueError, match="0/1"):
        conversions.array_to_joint_step(np.full(15, 2))
    msg.step = msg.step[:-1]
    with pytest.raises(JointValueError, match="14 steps for 15 names"):
        conversions.joint_step_to_array(msg)


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "mono8"])
def test_image_round_trip(encoding):
    rng = np.random.default_rng(0)
    shape = (160, 320, 3) if encoding != "mono8" else (160, 320)
    img = rng.integers(0, 256, size=shape, dtype=np.uint8)
    msg = conversions.array_to_image(img, encoding, stamp_ns=42, frame_id="cam")
    assert msg.step == 320 * (3 if encoding != "mono8" else 1)
    np.testing.assert_array_equal(conversions.image_to_array(msg), img)


@given(st.integers(1, 6), st.integers(1, 6), st.integers(0, 5), st.sampled_from(["rgb8", "mono8"]))
def test_padded_rows_decode(height, width, pad, encoding):
    ch = image_codec.CHANNELS[encoding]
    rng = np.random.default_rng(height * 31 + width)
    img = rng.integers(0, 256, size=(height, width, ch), dtype=np.uint8)
    step = width * ch + pad
    buf = np.zeros((height, step), dtype=np.uint8)
    buf[:, : width * ch] = img.reshape(height, -1)
    out = image_codec.decode(buf.tobytes(), height, width, encoding, step)
    np.testing.assert_array_equal(out.reshape(height, width, ch), img)


def test_image_rejects_bad_sizes_strides_and_encodings():
    msg = Image(height=2, width=2, encoding="rgb8", step=6, data=bytes(11))
    with pytest.raises(ImageFormatError, match="11 bytes"):
        conversions.image_to_array(msg)
    msg = Image(height=2, width=2, encoding="rgb8", step=5, data=bytes(10))
    with pytest.raises(ImageFormatError, match="shorter than a row"):
        conversions.image_to_array(msg)
    msg = Image(height=2, width=2, encoding="yuv422", step=4, data=bytes(8))
    with pytest.raises(ImageFormatError, match="unsupported image encoding"):
        conversions.image_to_array(msg)
    with pytest.raises(ImageFormatError, match="uint8"):
        conversions.array_to_image(np.zeros((2, 2, 3), dtype=np.float32))
    with pytest.raises(ImageFormatError, match="shape"):
        conversions.array_to_image(np.zeros((2, 2), dtype=np.uint8), "rgb8")
    with pytest.raises(ImageFormatError, match="positive"):
        conversions.array_to_image(np.zeros((0, 2, 3), dtype=np.uint8), "rgb8")


def test_diagnostic_array_holds_one_status_with_string_values() -> None:
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticStatus

    from hiro_msgs_py.conversions import diagnostic_array

    for level in (DiagnosticStatus.WARN, 1):
        msg = diagnostic_array("n: x", level, "why", {"a": 1, "b": "two"}, Time(sec=3, nanosec=4), hardware_id="hw")
        (status,) = msg.status
        assert status.level == DiagnosticStatus.WARN
        assert (status.name, status.message, status.hardware_id) == ("n: x", "why", "hw")
        assert [(kv.key, kv.value) for kv in status.values] == [("a", "1"), ("b", "two")]
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 4)
