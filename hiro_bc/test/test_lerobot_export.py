"""export_lerobot on real bags (hiro_teach's writer): bad input, selection, alignment, stats.

The LeRobot loader itself is exercised in test_lerobot_export_e2e.py on a recorded session.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiro_bc import lerobot_format as F
from hiro_bc.dataset import align_frames
from hiro_bc.export_lerobot_cli import main as export_main
from hiro_bc.labels import LabelRule
from hiro_msgs_py.joints import JOINT_NAMES
from hiro_teach import bag_io
from hiro_teach.episode_writer import EpisodeWriter, TopicSpec

JS, IMG = "sensor_msgs/msg/JointState", "sensor_msgs/msg/Image"


def _header(ns: int):  # noqa: ANN202
    t = bag_io.make_typestore().types
    return t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), frame_id="cam"
    )


def write_bag(
    path: Path,
    *,
    frames: int = 12,
    rate_hz: float = 15.0,
    size: tuple[int, int] = (16, 32),
    success: str = "true",
    task: str = "cup",
    joints: bool = True,
    camera: bool = True,
    finalise: bool = True,
    bad_frame: int | None = None,
    swap: tuple[int, int] | None = None,
    slow_after: int | None = None,
) -> Path:
    """An episode bag: joint_states at 100 Hz around ``frames`` camera frames at ``rate_hz``."""
    store = bag_io.make_typestore()
    t = store.types
    w = EpisodeWriter(
        path,
        storage="mcap",
        custom_data={"hiro.task": task, "hiro.operator": "bob", "hiro.calibration": "offsets: [0.5]\n"},
    )
    w.open()
    if joints:
        w.add_topic(TopicSpec("/joint_states", JS))
    if camera:
        w.add_topic(TopicSpec("/camera/image_raw", IMG))
    t0 = 10**18
    # frame i at (i + 0.5) periods; from ``slow_after`` on, every second period only
    at = [i + 0.5 + max(0, i - slow_after) if slow_after is not None else i + 0.5 for i in range(frames)]
    stamps = {i: t0 + int(a / rate_hz * 1e9) for i, a in enumerate(at)}
    end_ns = t0 + int((at[-1] + 0.5) / rate_hz * 1e9)
    events = [(t0 + i * 10_000_000, 0, i) for i in range(int((end_ns - t0) / 1e7) + 1)]
    events += [(stamps[i], 1, i) for i in range(frames)]
    if swap is not None:  # header stamps out of bag order (receive times stay in order)
        stamps[swap[0]], stamps[swap[1]] = stamps[swap[1]], stamps[swap[0]]
    for ns, kind, i in sorted(events):
        if kind == 0 and joints:
            q = 0.1 * np.sin(i / 20 + np.arange(15)) + 0.0002 * i + 0.2  # inside the joint limits
            q[0::3] -= 0.2
            msg = t[JS](
                header=_header(ns), name=list(JOINT_NAMES), position=q, velocity=np.zeros(0), effort=np.zeros(0)
            )
            w.write("/joint_states", ns, bytes(store.serialize_cdr(msg, JS)))
        elif kind == 1 and camera:
            h, wd = (size[0] // 2, size[1]) if i == bad_frame else size
            img = np.full((h, wd, 3), (i * 17) % 256, dtype=np.uint8)
            msg = t[IMG](
                header=_header(stamps[i]),
                height=h,
                width=wd,
                encoding="rgb8",
                is_bigendian=0,
                step=wd * 3,
                data=img.reshape(-1),
            )
            w.write("/camera/image_raw", ns, bytes(store.serialize_cdr(msg, IMG)))
    if finalise:
        w.close({"hiro.success": success, "hiro.episode_index": path.name[-1]})
    return path


def run_export(capsys, *args: str) -> tuple[int, str]:  # noqa: ANN001
    rc = export_main([*args, "--no-progress"])
    out = capsys.readouterr()
    return rc, out.out + out.err


def assert_nothing_written(out: Path) -> None:
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}.partial-*"))


def test_unfinalised_bag_points_to_recover(tmp_path, capsys):
    write_bag(tmp_path / "s" / "episode_0000")
    write_bag(tmp_path / "s" / "episode_0001", finalise=False)
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "ds"))
    assert rc == 1
    assert "recover" in text and "episode_0001" in text
    assert_nothing_written(tmp_path / "ds")


@pytest.mark.parametrize(
    ("kwargs", "missing"), [({"camera": False}, "camera/image_raw"), ({"joints": False}, "joint_states")]
)
def test_bag_without_camera_or_joints(tmp_path, capsys, kwargs, missing):
    write_bag(tmp_path / "s" / "episode_0000")
    write_bag(tmp_path / "s" / "episode_0001", **kwargs)
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "ds"))
    assert rc == 1
    assert f"no topic '{missing}'" in text and "episode_0001" in text
    assert_nothing_written(tmp_path / "ds")


@pytest.mark.parametrize(
    ("kwargs", "message"), [({"size": (20, 40)}, "mixed camera sizes"), ({"rate_hz": 10.0}, "mixed camera rates")]
)
def test_mixed_cameras(tmp_path, capsys, kwargs, message):
    write_bag(tmp_path / "s" / "episode_0000")
    write_bag(tmp_path / "s" / "episode_0001", **kwargs)
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "ds"))
    assert rc == 1
    assert message in text and "s/episode_0000" in text and "s/episode_0001" in text
    assert_nothing_written(tmp_path / "ds")


def test_camera_slowing_down_within_an_episode(tmp_path, capsys):
    write_bag(tmp_path / "s" / "episode_0000", frames=80, slow_after=40)  # 15 Hz, then 7.5 Hz
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "ds"))
    assert rc == 1 and "mixed camera rates" in text and "the dataset's fps is 15" in text
    assert_nothing_written(tmp_path / "ds")


def test_output_folder_exists_is_left_untouched(tmp_path, capsys):
    write_bag(tmp_path / "s" / "episode_0000")
    out = tmp_path / "ds"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(out))
    assert rc == 1 and "output folder exists" in text
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "mine"


def test_failure_while_encoding_leaves_nothing(tmp_path, capsys):
    write_bag(tmp_path / "s" / "episode_0000")
    write_bag(tmp_path / "s" / "episode_0001", bad_frame=5)  # size changes mid-episode
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "ds"))
    assert rc == 1 and "camera frame 5 is 32x8" in text
    assert_nothing_written(tmp_path / "ds")


def test_failed_and_unknown_left_out_unless_asked(tmp_path, capsys):
    write_bag(tmp_path / "s" / "episode_0000")
    write_bag(tmp_path / "s" / "episode_0001", success="false", task="ball")
    write_bag(tmp_path / "s" / "episode_0002", success="unknown")
    rc, _ = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "a"))
    assert rc == 0
    info = json.loads((tmp_path / "a/meta/info.json").read_text())
    assert (info["total_episodes"], info["total_tasks"], info["fps"]) == (1, 1, 15)
    rc, _ = run_export(
        capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "b"), "--include-failed", "--include-unknown"
    )
    assert rc == 0
    info = json.loads((tmp_path / "b/meta/info.json").read_text())
    assert (info["total_episodes"], info["total_tasks"]) == (3, 2)
    rc, _ = run_export(
        capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "c"), "--include-failed", "--task", "ball"
    )
    assert rc == 0
    assert json.loads((tmp_path / "c/meta/info.json").read_text())["total_episodes"] == 1
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "d"), "--task", "ball")
    assert rc == 1 and "no episode" in text
    assert_nothing_written(tmp_path / "d")


def test_align_frames_drops_outside_and_sorts():
    joint_ns = np.arange(0, 1_000_000_001, 10_000_000, dtype=np.int64)
    joint_q = np.outer(np.linspace(0.0, 1.0, joint_ns.size), np.ones(15))
    frames = np.array([500_000_000, -1, 100_000_000, 1_000_000_001, 300_000_000])
    a = align_frames(frames, joint_ns, joint_q, LabelRule())
    assert a.order.tolist() == [2, 4, 0]
    assert a.stamp_ns.tolist() == [100_000_000, 300_000_000, 500_000_000]
    np.testing.assert_allclose(a.positions[:, 0], [0.1, 0.3, 0.5])
    assert a.labels.shape == (3, 15)


def test_image_stats_equal_numpy_over_all_pixels():
    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 256, (9, 13, 3), dtype=np.uint8) for _ in range(4)]
    frames.append(np.full((9, 13, 3), 7, dtype=np.uint8))
    acc = F.ImageStats()
    for f in frames:
        acc.add(f)
    got = acc.stats()
    pixels = np.stack(frames).reshape(-1, 3).astype(np.float64) / 255.0
    want = F.vector_stats(pixels)
    assert got["count"].tolist() == [5]
    for name in ("min", "max", "mean", "std", "q01", "q10", "q50", "q90", "q99"):
        np.testing.assert_allclose(got[name].reshape(3), want[name], rtol=0, atol=1e-12, err_msg=name)


def test_frames_with_stamps_out_of_bag_order_are_sorted(tmp_path, capsys):
    import av

    write_bag(tmp_path / "s" / "episode_0000", swap=(3, 6))
    rc, text = run_export(capsys, "--data", str(tmp_path / "s"), "--out", str(tmp_path / "ds"))
    assert rc == 0, text
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "ds" / F.DATA_PATH.format(chunk_index=0, file_index=0))
    stamps = table.column(F.STAMP).to_numpy()
    assert (np.diff(stamps) > 0).all() and len(stamps) == 12
    video = tmp_path / "ds" / F.VIDEO_PATH.format(video_key=F.IMAGE, chunk_index=0, file_index=0)
    with av.open(str(video)) as container:
        grey = [float(f.to_ndarray(format="rgb24").mean()) for f in container.decode(video=0)]
    order = [0, 1, 2, 6, 4, 5, 3, 7, 8, 9, 10, 11]  # the bag's frames by header stamp
    np.testing.assert_allclose(grey, [(i * 17) % 256 for i in order], atol=2.0)
