"""The driver's serial port yanked in the middle of a recording (installed ``mcu_emulator``,
``driver`` and ``recorder``; the test publishes the camera).

The bag marks the gap: ``joint_states`` stop for as long as the link is down (the driver
publishes nothing while disconnected, never a stale pose) and the recorded ``/diagnostics``
carry the driver's ERROR "board not connected".  Training skips the gap: the dataset
(``hiro_bc.dataset.build_dataset``, what ``train`` uses) keeps exactly the frames whose
position and label need no joint state from inside it (``MAX_JOINT_GAP_S``)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import array_to_image
from hiro_msgs_py.tasks import CAMERA_HEIGHT_PX, CAMERA_RATE_HZ, CAMERA_WIDTH_PX
from hiro_teach import bag_io

from .rigs import DiagWatch, matched_publisher, start_driver_rig

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

DOWN_S = 1.5


def test_port_yanked_during_recording(start_exe: Any, ros_node: Any, tmp_path: Path) -> None:
    from sensor_msgs.msg import Image

    from hiro_bc.dataset import MAX_JOINT_GAP_S, build_dataset
    from hiro_bc.episode_reader import iter_images, read_episode_info, read_joint_states
    from hiro_bc.labels import LabelRule
    from hiro_interfaces.srv import StartEpisode, StopEpisode

    rig = start_driver_rig(start_exe, ros_node, tmp_path)
    start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={tmp_path}", "-p", "session_name:=yank", "-p", "diagnostics_rate_hz:=5.0"],
        ready="recorder ready",
    )
    rec_diag = DiagWatch(ros_node, "recorder: recording").attach()
    cam = matched_publisher(ros_node, Image, T.CAMERA_IMAGE, Q.CAMERA_PUBLISHER_QOS, timeout=20.0)
    start = ros_node.node.create_client(StartEpisode, T.START_EPISODE)
    stop = ros_node.node.create_client(StopEpisode, T.STOP_EPISODE)
    frame = np.zeros((CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX, 3), dtype=np.uint8)

    def film(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            cam.publish(array_to_image(frame, stamp_ns=time.time_ns(), frame_id=T.CAMERA_FRAME))
            ros_node.spin_for(1.0 / CAMERA_RATE_HZ)

    ros_node.spin_until(lambda: rec_diag.history, 10.0)
    res = ros_node.call(start, StartEpisode.Request(task="cup", operator_name="test"))
    assert res.success, res.message
    film(2.0)
    rig.emu("disconnect", seconds=DOWN_S)
    film(0.5)
    assert rig.diag.last()["connected"] == "False" or rig.diag.wait(lambda d: d["connected"] == "False", 5.0)
    deadline = time.monotonic() + 15.0
    while rig.diag.last().get("connected") != "True":
        if time.monotonic() > deadline:
            pytest.fail(f"the driver never reconnected: {rig.diag.last()}")
        film(0.2)
    film(2.0)
    stopped = ros_node.call(stop, StopEpisode.Request(success_label=True))
    assert stopped.success, stopped.message
    bag = Path(stopped.bag_path)

    # the bag marks the gap: no joint state while the port was gone, the driver's ERROR recorded
    joint_ns, _ = read_joint_states(bag)
    gaps = np.diff(joint_ns)
    k = int(np.argmax(gaps))
    gap = (int(joint_ns[k]), int(joint_ns[k + 1]))
    assert gaps[k] / 1e9 > 0.8 * DOWN_S, f"longest joint_states gap {gaps[k] / 1e9:.3f} s"
    # a loaded machine may stall the driver > MAX_JOINT_GAP_S elsewhere too: training skips all
    holes = [(int(joint_ns[i]), int(joint_ns[i + 1])) for i in np.flatnonzero(gaps > MAX_JOINT_GAP_S * 1e9)]
    errors = []
    with bag_io.open_episode(bag) as ep:
        for m in ep.messages(["/" + T.DIAGNOSTICS]):
            for s in m.msg.status:
                if "board link" in s.name and "not connected" in s.message:
                    errors.append(m.log_time_ns)
    assert errors and gap[0] - 1e9 <= min(errors) <= gap[1], "the bag's /diagnostics do not mark the gap"

    # training skips it: the frames kept are exactly those needing no joint state from inside it
    rule = LabelRule()
    frame_ns = np.array([ns for ns, _ in iter_images(bag)], dtype=np.int64)
    horizon = int(rule.horizon_s * 1e9)
    in_range = (frame_ns >= joint_ns[0]) & (frame_ns <= joint_ns[-1])

    def inside(t: np.ndarray, spans: list[tuple[int, int]]) -> np.ndarray:
        return np.any([(t > a) & (t < b) for a, b in spans], axis=0)

    touches = inside(frame_ns, holes) | inside(frame_ns + horizon, holes)
    want = int(np.count_nonzero(in_range & ~touches))
    in_yank = inside(frame_ns, [gap])
    assert np.count_nonzero(in_range & in_yank) >= DOWN_S * CAMERA_RATE_HZ * 0.5  # frames were filmed in the gap
    ds = build_dataset([read_episode_info(bag)], rule, tmp_path / "cache")
    assert len(ds) == want, (len(ds), want, len(frame_ns))
    print(
        f"\njoint_states gap {gaps[k] / 1e9:.3f} s ({len(holes)} > {MAX_JOINT_GAP_S} s); "
        f"{len(frame_ns)} frames, {len(ds)} in the training set"
    )
