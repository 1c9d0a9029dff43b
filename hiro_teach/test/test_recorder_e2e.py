"""End to end: the installed recorder as a separate process, test publishers over real DDS.

Covers: read-back equals what was published (order, stamps, content) for every topic; the
same bag read by the ``mcap`` package's reader; offered QoS and custom_data recorded; SIGKILL
mid-episode then ``recover`` (all but the last second back, earlier episodes intact);
SIGTERM finalises; discard; ``episodes``/``export_csv`` on the result; bad bags.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import array_to_image, array_to_joint_step, arrays_to_joint_state
from hiro_teach import bag_io

pytestmark = pytest.mark.e2e

H, W = 160, 320


class Publishers:
    """joint_states (reliable), camera/image_raw (best effort), joint_step, from the test node."""

    def __init__(self, node) -> None:  # noqa: ANN001
        from sensor_msgs.msg import Image, JointState

        from hiro_interfaces.msg import JointStep

        self.js = node.create_publisher(JointState, T.JOINT_STATES, Q.to_rclpy(Q.STATE_QOS))
        self.img = node.create_publisher(Image, T.CAMERA_IMAGE, Q.to_rclpy(Q.IMAGE_QOS))
        self.step = node.create_publisher(JointStep, T.JOINT_STEP, Q.to_rclpy(Q.COMMAND_QOS))
        self.sent: dict[str, list[tuple[int, Any]]] = {T.JOINT_STATES: [], T.CAMERA_IMAGE: [], T.JOINT_STEP: []}
        self.seq = 0

    def publish_one(self, with_image: bool) -> None:
        self.seq += 1
        stamp = time.time_ns()
        js = arrays_to_joint_state(np.full(15, self.seq * 1e-3), np.zeros(15), stamp_ns=stamp)
        self.js.publish(js)
        self.sent[T.JOINT_STATES].append((stamp, js))
        if with_image:
            frame = np.full((H, W, 3), self.seq % 256, dtype=np.uint8)
            img = array_to_image(frame, stamp_ns=stamp, frame_id=T.CAMERA_FRAME)
            self.img.publish(img)
            self.sent[T.CAMERA_IMAGE].append((stamp, img))
            step = array_to_joint_step(np.arange(15) % 2 == self.seq % 2, stamp_ns=stamp)
            self.step.publish(step)
            self.sent[T.JOINT_STEP].append((stamp, step))


def exe(name: str) -> Path:
    """An installed hiro_teach executable, resolved like ``ros2 run``."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix("hiro_teach")) / "lib" / "hiro_teach" / name


def decoded(topic: str, raws: list[bytes]) -> list[Any]:
    """CDR bytes -> rclpy messages of ``topic``'s type (to compare with what was published)."""
    from rclpy.serialization import deserialize_message

    from hiro_teach.recorder import KNOWN_TYPES
    from hiro_teach.recorder_node import message_class

    cls = message_class(KNOWN_TYPES[topic])
    return [deserialize_message(raw, cls) for raw in raws]


def same(topic: str, raws: list[bytes], sent: list[tuple[int, Any]]) -> bool:
    return decoded(topic, raws) == [msg for _, msg in sent]


def start_recorder(start_exe, out: Path, *extra: str):  # noqa: ANN001
    return start_exe(
        "hiro_teach",
        "recorder",
        [
            "--ros-args",
            "-p",
            f"output_dir:={out}",
            "-p",
            "session_name:=s1",
            "-p",
            "calibration_file:=" + str(write_calibration(out)),
            *extra,
        ],
        ready="recorder ready",
    )


def write_calibration(out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / "calibration.yaml"
    path.write_text("offsets: [0.1, 0.2]\n")
    return path


def clients(ros_node):  # noqa: ANN001
    from std_srvs.srv import Trigger

    from hiro_interfaces.srv import StartEpisode, StopEpisode

    n = ros_node.node
    return (
        n.create_client(StartEpisode, T.START_EPISODE),
        n.create_client(StopEpisode, T.STOP_EPISODE),
        n.create_client(Trigger, T.DISCARD_EPISODE),
    )


def wait_matched(ros_node, pubs: Publishers) -> None:  # noqa: ANN001
    ok = ros_node.spin_until(
        lambda: (
            pubs.js.get_subscription_count() > 0
            and pubs.img.get_subscription_count() > 0
            and pubs.step.get_subscription_count() > 0
        ),
        20,
    )
    assert ok, "recorder did not subscribe"


def record(ros_node, pubs: Publishers, n: int, period: float = 0.01) -> None:  # noqa: ANN001
    for i in range(n):
        pubs.publish_one(with_image=i % 5 == 0)
        ros_node.spin_for(period)


class RecorderStatus:
    """The recorder's latest ``/diagnostics`` values (``written <topic>`` counts the open episode)."""

    def __init__(self, node) -> None:  # noqa: ANN001
        from diagnostic_msgs.msg import DiagnosticArray

        self.values: dict[str, str] = {}
        node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, self._on_diag, Q.to_rclpy(Q.DIAGNOSTICS_QOS))

    def _on_diag(self, msg) -> None:  # noqa: ANN001
        for s in msg.status:
            if s.name == RECORDER_STATUS:
                self.values = {kv.key: kv.value for kv in s.values}

    def wait_written(self, ros_node, pubs: Publishers, timeout: float = 15.0) -> None:  # noqa: ANN001
        """Wait until the recorder reports every message the test published as written."""
        want = {f"written /{topic}": str(len(sent)) for topic, sent in pubs.sent.items()}
        ok = ros_node.spin_until(lambda: all(self.values.get(k) == n for k, n in want.items()), timeout)
        assert ok, f"the recorder did not report {want}; last diagnostics: {self.values}"


def start_episode(ros_node, start_cli, task: str = "cup"):  # noqa: ANN001
    from hiro_interfaces.srv import StartEpisode

    res = ros_node.call(start_cli, StartEpisode.Request(task=task, operator_name="alice", notes="n1"))
    assert res.success, res.message
    return res


def test_read_back_equals_published_and_mcap_reader(ros_node, start_exe, tmp_path):
    from hiro_interfaces.srv import StopEpisode

    proc = start_recorder(start_exe, tmp_path, "-p", "diagnostics_rate_hz:=5.0")
    pubs = Publishers(ros_node.node)
    status = RecorderStatus(ros_node.node)
    start_cli, stop_cli, _ = clients(ros_node)
    wait_matched(ros_node, pubs)
    res = start_episode(ros_node, start_cli)
    assert res.episode_index == 0
    record(ros_node, pubs, 150)
    status.wait_written(ros_node, pubs)  # every message arrived before stopping
    stop = ros_node.call(stop_cli, StopEpisode.Request(success_label=True, notes="good"))
    assert stop.success, stop.message
    assert stop.dropped_count == 0
    bag = tmp_path / "s1" / "episode_0000"
    assert Path(stop.bag_path) == bag

    with bag_io.open_episode(bag) as ep:
        meta = ep.metadata
        assert (meta.task, meta.operator, meta.episode_index, meta.success) == ("cup", "alice", 0, "true")
        assert meta.notes == "n1\ngood"
        assert meta.calibration == "offsets: [0.1, 0.2]\n"
        assert meta.software_version.startswith("hiro_teach ")
        for topic, sent in pubs.sent.items():
            got = list(ep.messages([topic], raw=True))
            assert same(topic, [m.raw for m in got], sent), topic  # order + content
            stamps = ep.header_stamps(topic)
            assert stamps.tolist() == [s for s, _ in sent], topic
            log_t = [m.log_time_ns for m in got]
            assert log_t == sorted(log_t)
            assert all(lt >= s for lt, (s, _) in zip(log_t, sent, strict=True))  # receive time
        # offered QoS of the publishers recorded
        assert ep.topic_info(T.CAMERA_IMAGE).offered_qos[0].reliability.name == "BEST_EFFORT"
        assert ep.topic_info(T.JOINT_STATES).offered_qos[0].reliability.name == "RELIABLE"
        traj = ep.joint_trajectory()
        assert traj.position.shape == (150, 15)
        np.testing.assert_allclose(traj.position[:, 0], np.arange(1, 151) * 1e-3)

    # an MCAP reader that is not rosbags
    from mcap.reader import make_reader

    with open(bag / "episode_0000.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        by_topic: dict[str, list[bytes]] = {}
        for schema, channel, message in reader.iter_messages():
            by_topic.setdefault(channel.topic, []).append(message.data)
            assert schema.encoding == "ros2msg"
    for topic, sent in pubs.sent.items():
        assert same(topic, by_topic["/" + topic], sent), topic
    assert proc.popen.poll() is None


def test_sigkill_then_recover_and_earlier_episodes_intact(ros_node, start_exe, tmp_path):
    from hiro_interfaces.srv import StopEpisode

    proc = start_recorder(start_exe, tmp_path, "-p", "flush_period_s:=0.5", "-p", "diagnostics_rate_hz:=5.0")
    pubs = Publishers(ros_node.node)
    status = RecorderStatus(ros_node.node)
    start_cli, stop_cli, _ = clients(ros_node)
    wait_matched(ros_node, pubs)
    start_episode(ros_node, start_cli)
    record(ros_node, pubs, 50)
    status.wait_written(ros_node, pubs)
    assert ros_node.call(stop_cli, StopEpisode.Request(success_label=False)).success
    first_sent = {t: list(v) for t, v in pubs.sent.items()}
    for v in pubs.sent.values():
        v.clear()

    start_episode(ros_node, start_cli)
    record(ros_node, pubs, 250)  # ~3 s
    kill_time = time.time_ns()
    os.killpg(proc.popen.pid, signal.SIGKILL)
    proc.popen.wait(10)

    s1 = tmp_path / "s1"
    killed = s1 / "episode_0001"
    with pytest.raises(bag_io.NeedsRecoveryError):
        bag_io.open_episode(killed)
    out = subprocess.run([str(exe("recover")), str(s1)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "recovered" in out.stdout

    with bag_io.open_episode(s1 / "episode_0000") as ep:  # earlier episode in full
        assert ep.metadata.success == "false"
        for topic, sent in first_sent.items():
            assert same(topic, [m.raw for m in ep.messages([topic], raw=True)], sent), topic
    with bag_io.open_episode(killed) as ep:
        assert ep.recovered and ep.metadata.success == "unknown"
        assert ep.metadata.task == "cup"
        for topic, sent in pubs.sent.items():
            got = [m.raw for m in ep.messages([topic], raw=True)]
            assert same(topic, got, sent[: len(got)]), topic  # a prefix, in order
            lost = [s for s, _ in sent[len(got) :]]
            assert not lost or min(lost) >= kill_time - 1_000_000_000, (
                f"{topic}: lost {len(lost)} messages older than 1 s before the kill"
            )
            if lost:
                print(
                    f"{topic}: lost the last {len(lost)} of {len(sent)} messages, "
                    f"{(kill_time - min(lost)) / 1e6:.0f} ms before the kill"
                )
    from mcap.reader import make_reader

    with open(killed / "episode_0001.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) > 0
    assert (killed / "episode_0001.mcap.killed").is_file()


def test_sigterm_finalises_and_discard(ros_node, start_exe, tmp_path):
    from std_srvs.srv import Trigger

    proc = start_recorder(start_exe, tmp_path, "-p", "storage:=sqlite3", "-p", "diagnostics_rate_hz:=5.0")
    pubs = Publishers(ros_node.node)
    status = RecorderStatus(ros_node.node)
    start_cli, _, discard_cli = clients(ros_node)
    wait_matched(ros_node, pubs)
    start_episode(ros_node, start_cli)
    record(ros_node, pubs, 20)
    assert ros_node.call(discard_cli, Trigger.Request()).success
    assert start_episode(ros_node, start_cli).episode_index == 0  # redo reuses the index
    for v in pubs.sent.values():
        v.clear()
    record(ros_node, pubs, 60)
    status.wait_written(ros_node, pubs)
    assert proc.stop(signal.SIGTERM) == 0  # finalised and exited cleanly, not escalated to SIGKILL
    assert "finalised episode 0" in proc.output()
    bag = tmp_path / "s1" / "episode_0000"
    with bag_io.open_episode(bag) as ep:
        assert ep.storage == "sqlite3"
        assert ep.metadata.success == "unknown"
        assert same(T.JOINT_STATES, [m.raw for m in ep.messages([T.JOINT_STATES], raw=True)], pubs.sent[T.JOINT_STATES])
    assert len(list((tmp_path / "s1" / ".discarded").iterdir())) == 1
    assert bag_io.list_episodes(tmp_path / "s1") == [bag]


RECORDER_STATUS = "recorder: recording"


def test_diagnostics_state_counts_and_dds_loss(ros_node, start_exe, tmp_path):
    """The recorder's /diagnostics over DDS: idle -> recording with per-topic counts, then a
    stalled recorder (SIGSTOP) loses best-effort images in DDS: counted per topic, WARN, and
    written + lost == published."""
    import yaml
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from hiro_interfaces.srv import StopEpisode

    seen: list[tuple[int, str, dict[str, str]]] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == RECORDER_STATUS:
                seen.append((s.level[0], s.message, {kv.key: kv.value for kv in s.values}))

    ros_node.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, on_diag, Q.to_rclpy(Q.DIAGNOSTICS_QOS))

    def wait_status(pred, what: str, timeout: float = 15.0):  # noqa: ANN001, ANN202
        start = len(seen)
        ok = ros_node.spin_until(lambda: any(pred(*x) for x in seen[start:]), timeout)
        assert ok, f"no recorder diagnostics with {what}; last: {seen[-1:] or 'none'}"
        return next(x for x in reversed(seen[start:]) if pred(*x))

    proc = start_recorder(start_exe, tmp_path, "-p", "diagnostics_rate_hz:=5.0")
    pubs = Publishers(ros_node.node)
    start_cli, stop_cli, _ = clients(ros_node)
    wait_matched(ros_node, pubs)
    level, _, v = wait_status(lambda lv, m, v: v["state"] == "idle", "state idle")
    assert level == DiagnosticStatus.OK[0] and v["episode"] == "-"
    assert v["queue_capacity"] == "2000" and v["error"] == "none"

    start_episode(ros_node, start_cli)
    record(ros_node, pubs, 50)  # 50 joint states, 10 images, 10 joint steps
    level, message, v = wait_status(
        lambda lv, m, v: v.get("written /joint_states") == "50" and v.get("written /camera/image_raw") == "10",
        "all 60 messages written",
    )
    assert v["state"] == "recording" and v["episode"] == "0"
    assert v["dropped /joint_states"] == "0" and v["messages_lost_dds"] == "0"
    assert int(v["bytes_written"]) > 10 * H * W * 3
    assert float(v["cpu_percent"]) > 0 and v["last_flush_age_s"] != "-"
    # OK unless a loaded machine delayed a flush beyond 2 x flush_period_s (then it says so)
    assert level == DiagnosticStatus.OK[0] or "last flush" in message, message

    # Stall the recorder (all its threads) while 30 best-effort frames go out.
    sent_before = len(pubs.sent[T.CAMERA_IMAGE])
    os.killpg(proc.popen.pid, signal.SIGSTOP)
    try:
        for _ in range(30):
            pubs.publish_one(with_image=True)
            ros_node.spin_for(1 / 30)
    finally:
        os.killpg(proc.popen.pid, signal.SIGCONT)
    ros_node.spin_for(0.5)
    record(ros_node, pubs, 25)  # later frames reveal a gap at the end of the stall
    sent = len(pubs.sent[T.CAMERA_IMAGE])
    level, message, v = wait_status(
        lambda lv, m, v: (
            int(v.get("lost_dds /camera/image_raw", "0")) > 0
            and int(v["written /camera/image_raw"]) + int(v["lost_dds /camera/image_raw"]) == sent
        ),
        "every frame written or counted lost",
    )
    assert level == DiagnosticStatus.WARN[0] and "lost in DDS" in message, message
    lost = int(v["lost_dds /camera/image_raw"])
    assert 0 < lost <= sent - sent_before
    stop = ros_node.call(stop_cli, StopEpisode.Request(success_label=True))
    assert stop.success and "lost in DDS" in stop.message, stop.message
    entry = yaml.safe_load((tmp_path / "s1" / "session.yaml").read_text())["episodes"][-1]
    assert entry["dds_lost"]["/camera/image_raw"] == lost
    with bag_io.open_episode(stop.bag_path) as ep:
        assert ep.topic_info(T.CAMERA_IMAGE).count == sent - lost
        assert ep.custom_data["hiro.dds_lost_count"] == str(sum(entry["dds_lost"].values()))
        assert ep.topic_info(T.DIAGNOSTICS).count > 0  # its own status is recorded too
    wait_status(lambda lv, m, v: v["state"] == "idle" and v["episode"] == "0", "idle again")
