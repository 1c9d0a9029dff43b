"""Pure tests: writer + reader round trip, flush bound, recovery, bad bags, tools, disk full."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from hiro_msgs_py.joints import JOINT_NAMES
from hiro_teach import bag_io
from hiro_teach.episode_stats import nearest_skew_s, topic_stats
from hiro_teach.episode_writer import EpisodeWriter, TopicSpec
from hiro_teach.errors import BagError, DiskFullError, NeedsRecoveryError, RecorderError
from hiro_teach.recorder import ERROR, OK, WARN, Recorder, RecorderConfig, RecorderStats, diagnostic_values
from hiro_teach.recovery import recover_episode
from hiro_teach.replay import schedule_s, tracking_error
from hiro_teach.tools import episodes_main, export_csv_main, recover_main

JS = "sensor_msgs/msg/JointState"
IMG = "sensor_msgs/msg/Image"


def header(t: dict, stamp_ns: int, frame_id: str) -> object:
    stamp = t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)


def js_bytes(i: int, stamp_ns: int) -> bytes:
    store = bag_io.make_typestore()
    t = store.types
    msg = t[JS](
        header=header(t, stamp_ns, ""),
        name=list(JOINT_NAMES),
        position=np.full(15, float(i)),
        velocity=np.zeros(15),
        effort=np.zeros(0),
    )
    return bytes(store.serialize_cdr(msg, JS))


def img_bytes(i: int, stamp_ns: int) -> bytes:
    store = bag_io.make_typestore()
    t = store.types
    msg = t[IMG](
        header=header(t, stamp_ns, "cam"),
        height=160,
        width=320,
        encoding="rgb8",
        is_bigendian=0,
        step=960,
        data=np.full(160 * 960, i % 256, dtype=np.uint8),
    )
    return bytes(store.serialize_cdr(msg, IMG))


def write_bag(
    path: Path, n: int = 50, storage: str = "mcap", close: bool = True, custom: dict[str, str] | None = None
) -> list[bytes]:
    w = EpisodeWriter(path, storage=storage, custom_data=custom or {"hiro.task": "cup"})
    w.open()
    w.add_topic(TopicSpec("/joint_states", JS))
    w.add_topic(TopicSpec("/camera/image_raw", IMG))
    sent = []
    for i in range(n):
        t = 10**18 + i * 5_000_000
        data = js_bytes(i, t)
        w.write("/joint_states", t, data)
        sent.append(data)
        if i % 6 == 0:
            w.write("/camera/image_raw", t + 1, img_bytes(i, t))
    if close:
        w.close({"hiro.success": "true", "hiro.episode_index": "0"})
    return sent


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_and_metadata(tmp_path, storage):
    sent = write_bag(tmp_path / "episode_0000", storage=storage)
    with bag_io.open_episode(tmp_path / "episode_0000") as ep:
        assert ep.storage == storage
        assert ep.metadata.task == "cup" and ep.metadata.success == "true"
        assert [m.raw for m in ep.messages(["joint_states"], raw=True)] == sent
        traj = ep.joint_trajectory("joint_states")
        assert traj.position.shape == (50, 15) and traj.velocity is not None
        np.testing.assert_array_equal(traj.position[:, 3], np.arange(50.0))
        assert traj.effort is None
        assert ep.topic_info("camera/image_raw").count == 9
        assert ep.duration_s == pytest.approx(49 * 0.005, abs=1e-6)
    assert not (tmp_path / "episode_0000" / bag_io.SIDECAR_NAME).exists()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_flush_then_abandon_then_recover(tmp_path, storage):
    """Everything written before the last flush survives a writer that never closes."""
    bag = tmp_path / "s" / "episode_0003"
    w = EpisodeWriter(bag, storage=storage, custom_data={"hiro.task": "faucet"})
    w.open()
    w.add_topic(TopicSpec("/joint_states", JS))
    for i in range(40):
        w.write("/joint_states", 1000 + i, js_bytes(i, 1000 + i))
    w.flush()
    for i in range(40, 60):  # never flushed: lost, like the last < flush_period of a kill
        w.write("/joint_states", 1000 + i, js_bytes(i, 1000 + i))
    with pytest.raises(NeedsRecoveryError, match="recover"):
        bag_io.open_episode(bag)
    report = recover_episode(bag)
    assert report.message_count == 40
    with bag_io.open_episode(bag) as ep:
        assert ep.recovered and ep.metadata.task == "faucet" and ep.metadata.success == "unknown"
        assert ep.message_count == 40
    with pytest.raises(BagError, match="already finalised"):
        recover_episode(bag)


def test_recorder_core_drops_are_counted_and_indices_continue(tmp_path):
    cfg = RecorderConfig(output_dir=str(tmp_path), session_name="s", queue_size=10, flush_period_s=0.1)
    rec = Recorder(cfg)
    specs = [TopicSpec("/joint_states", JS)]
    index, path = rec.start_episode(specs, task="cup")
    assert index == 0
    data = js_bytes(0, 1)
    offered = sum(rec.offer("/joint_states", 10 + i, data) for i in range(5000))
    rec.note_lost("/joint_states", 3)  # what the node's DDS message_lost events report
    result = rec.stop_episode(success=True)
    assert result.message_count == offered
    assert result.dropped_count == 5000 - offered  # every message is written or counted
    assert result.lost == {"/joint_states": 3}
    custom = bag_io.read_custom_data(path)
    assert custom["hiro.dropped_count"] == str(result.dropped_count)
    assert custom["hiro.dds_lost_count"] == "3"
    stats = rec.stats()  # idle now: the last episode's figures stay visible
    assert (stats.state, stats.episode, stats.queue_capacity) == ("idle", 0, 10)
    assert stats.received == {"/joint_states": 5000}
    assert stats.written == {"/joint_states": offered}
    assert stats.dropped == {"/joint_states": 5000 - offered}
    assert stats.bytes_written == offered * len(data) and stats.last_flush_age_s is None
    level, message, values = diagnostic_values(stats, 0.25)
    if 5000 - offered:
        assert level == WARN and f"{5000 - offered} dropped" in message
    assert "3 lost in DDS" in message and level == WARN
    assert values["dropped /joint_states"] == str(5000 - offered)
    assert values["lost_dds /joint_states"] == "3" and values["cpu_percent"] == "25.0"
    session = yaml.safe_load((tmp_path / "s" / "session.yaml").read_text())
    assert session["episodes"][-1]["dds_lost"] == {"/joint_states": 3}
    rec.close()
    rec2 = Recorder(cfg)  # the same session continues numbering, nothing overwritten
    assert rec2.start_episode(specs)[0] == 1
    rec2.discard_episode()
    assert rec2.start_episode(specs)[0] == 1
    with pytest.raises(RecorderError, match="recording"):
        rec2.start_episode(specs)
    rec2.close()
    assert [p.name for p in bag_io.list_episodes(tmp_path / "s")] == ["episode_0000", "episode_0001"]


def test_diagnostic_levels():
    base = RecorderStats(
        state="recording",
        episode=4,
        queue_depth=3,
        queue_capacity=2000,
        received={"/a": 10},
        written={"/a": 7},
        dropped={},
        lost={},
        bytes_written=700,
        write_rate_msg_s=7.0,
        write_rate_bytes_s=700.0,
        last_flush_age_s=0.2,
        flush_period_s=0.5,
        error="",
        disk_full=False,
    )
    level, message, values = diagnostic_values(base, 0.1)
    assert (level, message) == (OK, "recording episode 4")
    assert values["queue_depth"] == "3" and values["written /a"] == "7"
    assert values["messages_received"] == "10" and values["write_rate_mb_s"] == "0.001"
    stale = replace(base, last_flush_age_s=1.2)  # > 2 x flush_period_s
    level, message, _ = diagnostic_values(stale, 0.1)
    assert level == WARN and "last flush 1.20 s ago" in message
    assert diagnostic_values(replace(stale, state="idle"), None)[0] == OK
    level, message, _ = diagnostic_values(replace(base, dropped={"/a": 2}), None)
    assert level == WARN and "2 dropped (queue full)" in message
    level, message, _ = diagnostic_values(replace(base, error="x: write failed (EIO)"), None)
    assert level == ERROR and message == "write error: x: write failed (EIO)"


def test_config_validation_shows_bad_value():
    with pytest.raises(ValueError, match="'zip'"):
        RecorderConfig(storage="zip")
    with pytest.raises(ValueError, match="5.0"):
        RecorderConfig(flush_period_s=5.0)
    with pytest.raises(ValueError, match="pkg/msg/Type"):
        RecorderConfig(topics=["x=Bad"])
    with pytest.raises(ValueError, match="diagnostics_rate_hz.*50"):
        RecorderConfig(diagnostics_rate_hz=50)


@pytest.fixture
def small_disk(tmp_path):
    """A real 8 MiB tmpfs.  Mounting needs root: as root (CI runs as root) or with HIRO_CI set
    (``.ci/run``), a failed mount fails the test; only a non-root run outside CI skips it."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    mount = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if mount.returncode != 0:
        if os.geteuid() == 0 or os.environ.get("HIRO_CI"):
            pytest.fail(f"cannot mount an 8 MiB tmpfs for the disk-full test: {mount.stderr.strip()}")
        pytest.skip("mounting a tmpfs needs root (the test runs in CI, as root)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_full_disk_is_a_clear_error_and_earlier_episodes_stay(small_disk):
    cfg = RecorderConfig(output_dir=str(small_disk), session_name="s", flush_period_s=0.1)
    rec = Recorder(cfg)
    specs = [TopicSpec("/joint_states", JS), TopicSpec("/camera/image_raw", IMG)]
    rec.start_episode(specs, task="cup")
    for i in range(20):
        rec.offer("/joint_states", 10 + i, js_bytes(i, 10 + i))
    first = rec.stop_episode(success=True)
    assert not first.error
    rec.start_episode(specs)
    image = img_bytes(1, 1)
    for i in range(60):  # 60 x 150 kB > the 6 MiB left after the reserve
        rec.offer("/camera/image_raw", 100 + i, image)
    deadline = time.monotonic() + 10
    while not rec.stats().error and time.monotonic() < deadline:
        time.sleep(0.05)
    level, message, values = diagnostic_values(rec.stats(), None)  # ERROR while it lasts
    assert level == ERROR and message.startswith("disk full: ") and "episode_0001" in message
    result = rec.stop_episode(success=True)
    assert "disk full" in result.error and "episode_0001" in result.error
    assert "\n" not in result.error
    rec.close()
    with bag_io.open_episode(small_disk / "s" / "episode_0000") as ep:
        assert ep.message_count == 20 and ep.metadata.success == "true"
    with pytest.raises(DiskFullError, match="disk full"):
        w = EpisodeWriter(small_disk / "s" / "big", fsync=False)
        w.open()
        w.add_topic(TopicSpec("/camera/image_raw", IMG))
        for i in range(60):  # more than the whole 8 MiB
            w.write("/camera/image_raw", i, image)
            w.flush()


def test_bad_bags_give_one_line_errors_and_nothing_is_overwritten(tmp_path, capsys):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "metadata.yaml").write_text("hello: [unclosed\n")
    corrupt = tmp_path / "episode_0000"
    write_bag(corrupt)
    mcap_file = corrupt / "episode_0000.mcap"
    mcap_file.write_bytes(mcap_file.read_bytes()[:3000])  # truncated, but has metadata.yaml
    killed_foreign = tmp_path / "episode_0001"
    killed_foreign.mkdir()
    (killed_foreign / "episode_0001.mcap").write_bytes(b"not an mcap file at all")
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}

    for path, text in [(foreign, "invalid YAML"), (tmp_path / "nope", "does not exist"), (tmp_path, "missing")]:
        with pytest.raises(BagError, match=text) as info, bag_io.open_episode(path) as ep:
            list(ep.messages())
        assert str(path) in str(info.value)
    with pytest.raises(BagError, match="episode_0000"), bag_io.open_episode(corrupt) as ep:
        list(ep.messages())
    assert episodes_main([str(tmp_path)]) == 1
    assert recover_main([str(killed_foreign)]) == 1
    assert export_csv_main([str(foreign), "-o", str(tmp_path / "x.csv")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "not an MCAP file" in err and str(killed_foreign) in err
    assert all(len(line) < 400 for line in err.splitlines())
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before


def test_episodes_table_and_csv_export(tmp_path, capsys):
    session = tmp_path / "s"
    write_bag(session / "episode_0000")
    assert episodes_main([str(session)]) == 0
    out = capsys.readouterr().out
    assert "episode_0000" in out and "/joint_states" in out and "200.0 Hz" in out
    assert "cup" in out and "true" in out
    csv_path = tmp_path / "ep.csv"
    assert export_csv_main([str(session / "episode_0000"), "-o", str(csv_path)]) == 0
    rows = csv_path.read_text().splitlines()
    assert rows[0].split(",")[:3] == ["log_time_ns", "stamp_ns", f"pos_{JOINT_NAMES[0]}"]
    assert len(rows) == 51 and rows[5].split(",")[2] == "4.0"
    assert export_csv_main([str(session / "episode_0000"), "-o", str(csv_path)]) == 1  # exists
    assert "not overwriting" in capsys.readouterr().err


def test_stats_and_tracking_error():
    s = topic_stats("t", np.array([0, 10, 20, 30, 100], dtype=np.int64) * 1_000_000)
    assert s.count == 5 and s.gaps == 1 and s.max_gap_s == pytest.approx(0.07)
    skew = nearest_skew_s(np.array([5, 31]), np.array([0, 10, 30]))
    np.testing.assert_allclose(skew * 1e9, [5, 1])  # a tie goes to the earlier one
    t = schedule_s(np.array([0, 10**9, 2 * 10**9]), 2.0)
    np.testing.assert_allclose(t, [0, 0.5, 1.0])
    rec_t = np.linspace(0, 2, 201)
    rec_q = np.sin(rec_t)[:, None] * np.ones((1, 15))
    rep_t = np.linspace(0, 2.5, 251)
    rep_q = np.sin(rep_t - 0.1)[:, None] * np.ones((1, 15))  # lags 100 ms
    err = tracking_error(rec_t, rec_q, rep_t, rep_q)
    assert err.lag_s == pytest.approx(0.1, abs=0.011)
    assert (err.rms_lag_deg < 0.2).all() and (err.rms_deg > 3).all()
    assert "thumb_mcp_roll" in err.table()


def test_rosbags_internals_this_writer_relies_on(tmp_path):
    """A rosbags update that renames these breaks the flush bound: fail loudly here."""
    w = EpisodeWriter(tmp_path / "b")
    w.open()
    storage = w._writer.storage  # noqa: SLF001
    assert callable(storage.close_chunk) and hasattr(storage, "bio") and hasattr(storage, "chunk")
    w.abort()
    shutil.rmtree(tmp_path / "b")
    assert not os.path.exists(tmp_path / "b")
