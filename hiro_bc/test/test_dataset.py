"""Datasets from real bags on disk (MCAP and sqlite3): pairing, labels, cache, split by episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hiro_bc import dataset as ds
from hiro_bc import episode_reader, synthetic
from hiro_bc.errors import DatasetError, EpisodeError
from hiro_bc.labels import LabelRule, step_labels
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.tasks import CAMERA_RATE_HZ


def test_reader_sees_the_layout(recordings: Path) -> None:
    paths = episode_reader.find_episodes([recordings])
    keys = [episode_reader.read_episode_info(p).key for p in paths]
    assert keys == [
        "session_a/episode_0000",
        "session_a/episode_0001",
        "session_a/episode_0002",
        "session_a/episode_0003",
        "session_b/episode_0000",
        "session_b/episode_0001",
    ]
    info = episode_reader.read_episode_info(paths[-1])
    assert (info.task, info.success, info.episode_index, info.operator) == ("cup", "false", 1, "synthetic")
    sqlite = recordings / "session_b" / "episode_0000"
    assert any(p.suffix == ".db3" for p in sqlite.iterdir())
    stamps, q = episode_reader.read_joint_states(sqlite)
    assert q.shape == (stamps.size, 15) and np.all(np.diff(stamps) > 0)
    frames = list(episode_reader.iter_images(sqlite))
    assert len(frames) == 24 and frames[0][1].shape == (160, 320, 3)


def test_reader_drops_readings_beyond_the_joint_limits() -> None:
    hand = load_hand_model(None)
    lo, hi = hand.lower_limits, hand.upper_limits
    tol = episode_reader.JOINT_LIMIT_TOLERANCE_RAD
    mid = (lo + hi) / 2
    rows = np.array([mid, mid, mid, mid, mid, mid, mid])
    rows[1, 3] = hi[3] + 0.9 * tol  # past the stop by less than the tolerance: a reading
    rows[2, 7] = lo[7] - 0.9 * tol
    rows[3, 3] = hi[3] + 1.1 * tol  # further out: not a pose
    rows[4, 14] = lo[14] - 1e300
    rows[5, 0] = np.nan
    rows[6, 9] = np.inf
    keep = episode_reader.usable_rows(rows)
    assert keep.tolist() == [True, True, True, False, False, False, False]
    # explicit limits: the same rule against them
    assert episode_reader.usable_rows(rows[:1], (mid + 1.0, mid + 2.0)).tolist() == [False]


def test_only_successful_episodes_by_default(recordings: Path) -> None:
    infos = ds.select_episodes([recordings])
    assert len(infos) == 5 and all(i.success == "true" for i in infos)
    with pytest.raises(DatasetError, match=r"\('cup', 'false'\)"):
        ds.select_episodes([recordings], tasks=("faucet",))


def test_pairing_labels_and_cache(recordings: Path, tmp_path: Path, monkeypatch) -> None:
    rule = LabelRule()
    infos = ds.select_episodes([recordings / "session_a"])
    data = ds.build_dataset(infos, rule, tmp_path)
    assert len(data) == 4 * 24 and data.frames.shape == (96, 160, 320, 3)
    assert isinstance(data.frames, np.memmap)
    # the labels are those of the recorded trajectory at the frame stamps
    path = infos[0].path
    jt, jq = episode_reader.read_joint_states(path)
    fns = np.array([ns for ns, _ in episode_reader.iter_images(path)])
    np.testing.assert_array_equal(data.labels[data.episode == 0], step_labels(fns, jt, jq, rule))
    # positions interpolated at the frame time: frame k of the synthetic trajectory
    t = np.arange(24) / CAMERA_RATE_HZ
    want = synthetic.synthetic_trajectory(t, 24 / CAMERA_RATE_HZ)
    np.testing.assert_allclose(data.positions[data.episode == 0], want, atol=1e-6)
    first = next(episode_reader.iter_images(path))[1]
    np.testing.assert_array_equal(data.frames[0], first)
    # same bags and rule: the cache is reused without decoding a bag again
    monkeypatch.setattr(episode_reader, "iter_images", lambda p: pytest.fail("decoded again"))
    again = ds.build_dataset(infos, rule, tmp_path)
    assert again.fingerprint == data.fingerprint
    # another rule: another fingerprint (and so another cache)
    assert ds.fingerprint([i.path for i in infos], LabelRule("lookahead")) != data.fingerprint


def test_fingerprint_follows_bag_content(tmp_path: Path) -> None:
    ep = synthetic.write_episode(tmp_path / "s" / "episode_0000", n_frames=4)
    before = ds.fingerprint([ep], LabelRule())
    store = next(p for p in ep.iterdir() if p.suffix == ".mcap")
    data = bytearray(store.read_bytes())
    data[len(data) // 2] ^= 0xFF
    store.write_bytes(bytes(data))
    assert ds.fingerprint([ep], LabelRule()) != before


def test_split_by_episode_never_by_frame(recordings: Path, tmp_path: Path) -> None:
    data = ds.build_dataset(ds.select_episodes([recordings]), LabelRule(), tmp_path)
    train, val = ds.split_by_episode(data, 0.2, seed=0)
    assert len(val) == 1 and len(train) == 4 and not set(train) & set(val)
    assert ds.split_by_episode(data, 0.2, seed=0) == (train, val)
    ti, vi = data.indices_of(set(train)), data.indices_of(set(val))
    assert len(ti) + len(vi) == len(data)
    assert not set(data.episode[ti].tolist()) & set(data.episode[vi].tolist())
    assert ds.split_by_episode(data, 0.0, seed=0) == (sorted(train + val), [])
    stats = ds.label_stats(data.labels)
    assert stats["index_pip"]["positives"] == int(data.labels[:, 5].sum()) > 0
    assert stats["index_mcp_roll"]["positives"] == 0
    assert "index_pip" in ds.format_label_stats(stats)


def test_bad_episodes_are_refused_clearly(tmp_path: Path) -> None:
    with pytest.raises(EpisodeError, match="no such file"):
        episode_reader.find_episodes([tmp_path / "nothing"])
    bad = tmp_path / "episode_bad"
    bad.mkdir()
    (bad / "metadata.yaml").write_text("not: [a bag")
    with pytest.raises(EpisodeError, match="not a readable rosbag2 bag"):
        episode_reader.read_episode_info(bad)
    from rosbags.rosbag2 import Writer

    empty = tmp_path / "episode_empty"
    w = Writer(empty, version=9)
    w.open()
    w.close()
    with pytest.raises(EpisodeError, match="no topic 'joint_states'"):
        episode_reader.read_joint_states(empty)


LOWER = load_hand_model(None).lower_limits
"""The synthetic recorder episode rises from the joints' lower limits (inside them throughout)."""


def _recorder_episode(path: Path, n_frames: int = 6, finalise: bool = True) -> Path:
    """An episode written by hiro_teach's own EpisodeWriter (the recorder's writer), with the
    recorder's fully qualified topics and an extra hiro_interfaces/JointStep topic."""
    from hiro_teach.bag_io import make_typestore
    from hiro_teach.episode_writer import EpisodeWriter, TopicSpec

    store = make_typestore()
    Time = store.types["builtin_interfaces/msg/Time"]
    Header = store.types["std_msgs/msg/Header"]
    writer = EpisodeWriter(
        path,
        storage="mcap",
        fsync=False,
        custom_data={"hiro.task": "cup", "hiro.success": "true", "hiro.episode_index": "0", "hiro.operator": "ada"},
    )
    writer.open()
    for name, msgtype in (
        ("/camera/image_raw", "sensor_msgs/msg/Image"),
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/joint_step", "hiro_interfaces/msg/JointStep"),
    ):
        writer.add_topic(TopicSpec(name, msgtype))
    t0 = 2_000_000_000_000
    for k in range(n_frames * 14):  # joint states at 14x the camera rate
        ns = t0 + k * 66_666_667 // 14
        hdr = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
        js = store.types["sensor_msgs/msg/JointState"](
            header=hdr,
            name=list(synthetic.JOINT_NAMES),
            position=LOWER + 0.002 * k,
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        writer.write("/joint_states", ns, store.serialize_cdr(js, "sensor_msgs/msg/JointState"))
        if k % 14 == 0:
            img = synthetic.synthetic_image(k / (14 * n_frames))
            msg = store.types["sensor_msgs/msg/Image"](
                header=hdr, height=160, width=320, encoding="rgb8", is_bigendian=0, step=960, data=img.reshape(-1)
            )
            writer.write("/camera/image_raw", ns, store.serialize_cdr(msg, "sensor_msgs/msg/Image"))
            step = store.types["hiro_interfaces/msg/JointStep"](
                header=hdr,
                name=list(synthetic.JOINT_NAMES),
                step=np.ones(15, dtype=bool),
                direction=np.zeros(0, dtype=np.int8),
            )
            writer.write("/joint_step", ns, store.serialize_cdr(step, "hiro_interfaces/msg/JointStep"))
    if finalise:
        writer.close()
    else:
        writer.flush()
        writer.abort()
    return path


def test_reads_what_the_recorder_writes(tmp_path: Path) -> None:
    ep = _recorder_episode(tmp_path / "session" / "episode_0000")
    info = ds.select_episodes([tmp_path])[0]
    assert (info.key, info.operator) == ("session/episode_0000", "ada")
    data = ds.build_dataset([info], LabelRule(), tmp_path / "cache")
    # the last frame has no joint state past it, so horizon lookups hold; all frames kept
    assert len(data) == 6
    # 0.002 rad per joint sample from the lower limits, 14 samples per frame: 0.028 rad (1.6 deg,
    # more than a step) ahead per frame
    assert data.labels[:-1].all()
    np.testing.assert_allclose(data.positions[:, 0], LOWER[0] + 0.028 * np.arange(6), atol=1e-6)
    assert ep.is_dir()


def test_killed_bag_asks_for_recovery(tmp_path: Path) -> None:
    _recorder_episode(tmp_path / "session" / "episode_0000", finalise=False)
    with pytest.raises(EpisodeError, match="recover"):
        ds.select_episodes([tmp_path])
