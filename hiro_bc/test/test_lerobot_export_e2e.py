"""End to end: a session recorded by the installed recorder over real DDS, exported by the
installed ``export_lerobot``, loaded by the ``lerobot-dataset`` package's ``LeRobotDataset``
(in .venv-lerobot, offline) and compared with the bags.

The session is exported twice, with each video codec.  Numbers are compared exactly: the
expected state/action are computed here from the bag read through hiro_teach's reader (not
hiro_bc's), at the kept frames' stamps.  Images: both codecs are lossy (4:2:0); each decoded
frame must be within ``CODEC_ERROR[codec]`` of the published frame: (mean absolute error in grey
levels over its pixels, PSNR in dB).
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from hiro_bc import lerobot_format as F
from hiro_bc.labels import LabelRule, step_labels
from hiro_bc.synthetic import synthetic_image
from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import array_to_image, arrays_to_joint_state
from hiro_msgs_py.joints import JOINT_NAMES
from hiro_teach import bag_io
from tests.harness import executable_path

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
LEROBOT_PYTHON = REPO / ".venv-lerobot" / "bin" / "python"
CHECK = Path(__file__).with_name("lerobot_loader_check.py")
CAMERA_HZ, JOINT_HZ = 15.0, 100.0
CODEC_ERROR = {"h264": (2.5, 36.0), "libsvtav1": (3.0, 32.0)}  # (max mean abs error, min PSNR dB)
EPISODES = (("cup", True, 3.0), ("cup", False, 1.5), ("ball", True, 2.5))


def record_session(ros_node, start_exe, out: Path) -> dict[int, np.ndarray]:  # noqa: ANN001
    """Record EPISODES; returns the published camera frames by header stamp."""
    from sensor_msgs.msg import Image, JointState

    from hiro_interfaces.srv import StartEpisode, StopEpisode

    calibration = out / "calibration.yaml"
    out.mkdir(parents=True)
    calibration.write_text("offsets: [0.1, 0.2]\n")
    start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={out}", "-p", "session_name:=s1", "-p", f"calibration_file:={calibration}"],
        ready="recorder ready",
    )
    node = ros_node.node
    js = node.create_publisher(JointState, T.JOINT_STATES, Q.to_rclpy(Q.STATE_QOS))
    img = node.create_publisher(Image, T.CAMERA_IMAGE, Q.to_rclpy(Q.IMAGE_QOS))
    start = node.create_client(StartEpisode, T.START_EPISODE)
    stop = node.create_client(StopEpisode, T.STOP_EPISODE)
    assert ros_node.spin_until(lambda: js.get_subscription_count() > 0 and img.get_subscription_count() > 0, 20), (
        "recorder did not subscribe"
    )
    frames: dict[int, np.ndarray] = {}
    for task, success, duration in EPISODES:
        res = ros_node.call(start, StartEpisode.Request(task=task, operator_name="alice"))
        assert res.success, res.message
        t0 = time.monotonic()
        next_js = next_img = t0
        n = 0
        while (now := time.monotonic()) - t0 < duration:
            if now >= next_js:
                stamp = time.time_ns()
                q = 0.4 + 0.3 * np.sin(2.0 * (now - t0) + np.arange(15) / 3.0)
                q[0::3] -= 0.4  # rolls about 0: every reading inside the joint limits
                js.publish(arrays_to_joint_state(q, stamp_ns=stamp))
                next_js += 1.0 / JOINT_HZ
            if now >= next_img:
                stamp = time.time_ns()
                frame = synthetic_image((now - t0) / duration, brightness=0.8 + 0.1 * (n % 3))
                img.publish(array_to_image(frame, stamp_ns=stamp, frame_id=T.CAMERA_FRAME))
                frames[stamp] = frame
                next_img += 1.0 / CAMERA_HZ
                n += 1
            ros_node.spin_for(0.002)
        ros_node.spin_for(0.3)  # the last messages arrive before stopping
        res = ros_node.call(stop, StopEpisode.Request(success_label=success))
        assert res.success, res.message
    return frames


def expected_episode(bag: Path, rule: LabelRule) -> dict[str, np.ndarray]:
    """What the export must hold for one bag, from hiro_teach's reader and numpy only."""
    with bag_io.open_episode(bag) as ep:
        traj = ep.joint_trajectory(T.JOINT_STATES)
        cam = ep.header_stamps(T.CAMERA_IMAGE)
    jt = traj.stamp_ns
    cam = np.sort(cam[(cam >= jt[0]) & (cam <= jt[-1])])

    def interp(at: np.ndarray) -> np.ndarray:
        x, xp = (at - jt[0]).astype(np.float64), (jt - jt[0]).astype(np.float64)
        return np.stack([np.interp(x, xp, traj.position[:, j]) for j in range(15)], axis=1)

    return {
        "stamp_ns": cam,
        "observation.state": interp(cam).astype(np.float32),
        "action": interp(cam + round(rule.horizon_s * 1e9)).astype(np.float32),
        "action.joint_step": step_labels(cam, jt, traj.position, rule).astype(np.float32),
    }


def load_with_lerobot(datasets: list[Path], work: Path) -> list[tuple[dict[str, np.ndarray], dict]]:
    """Each dataset as LeRobotDataset sees it (one loader process for all)."""
    if not LEROBOT_PYTHON.is_file():
        pytest.fail(f"{LEROBOT_PYTHON} missing: run tools/setup_lerobot.sh (make setup does)")
    work.mkdir()
    env = {
        "PATH": os.environ["PATH"],
        "HOME": str(work),
        "HF_HOME": str(work / "hf"),
        "HF_HUB_OFFLINE": "1",
        "HF_DATASETS_OFFLINE": "1",
    }
    outs = [work / f"loaded_{d.name}.npz" for d in datasets]
    pairs = [str(x) for d, o in zip(datasets, outs, strict=True) for x in (d, o)]
    proc = subprocess.run(
        [str(LEROBOT_PYTHON), str(CHECK), *pairs], env=env, capture_output=True, text=True, timeout=400
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    loaded = []
    for out in outs:
        with np.load(out) as arrays:
            loaded.append((dict(arrays), json.loads(out.with_suffix(".json").read_text())))
    return loaded


@pytest.mark.timeout(900)  # a recording, two exports and the loader: minutes on a busy machine
def test_recorded_session_loads_in_lerobot_equal_to_the_bags(ros_node, start_exe, tmp_path):
    frames = record_session(ros_node, start_exe, tmp_path / "rec")
    session = tmp_path / "rec" / "s1"
    datasets = []
    for codec in F.VIDEO_CODECS:
        dataset = tmp_path / f"lerobot_{codec}"
        proc = subprocess.run(
            [
                str(executable_path("hiro_bc", "export_lerobot")),
                "--data",
                str(session),
                "--out",
                str(dataset),
                "--vcodec",
                codec,
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        for key in ("s1/episode_0000", "s1/episode_0002"):  # one progress bar per episode
            assert f"{key}: 100%" in proc.stderr
        assert "s1/episode_0001" not in proc.stderr  # the failed episode is left out
        datasets.append(dataset)
    results = load_with_lerobot(datasets, tmp_path / "loader")
    for codec, (loaded, meta) in zip(F.VIDEO_CODECS, results, strict=True):
        check_dataset(loaded, meta, codec, session, frames)


def check_dataset(
    loaded: dict[str, np.ndarray], meta: dict, codec: str, session: Path, frames: dict[int, np.ndarray]
) -> None:
    print(meta["repr"])
    rule = LabelRule()
    want = [expected_episode(session / f"episode_{i:04d}", rule) for i in (0, 2)]
    lengths = [len(w["stamp_ns"]) for w in want]
    assert meta["num_episodes"] == 2 and meta["num_frames"] == sum(lengths)
    assert meta["episodes"]["length"] == lengths
    assert meta["codebase_version"] == F.CODEBASE_VERSION and meta["fps"] == 15
    assert meta["video_keys"] == [F.IMAGE]
    assert meta["features"][F.IMAGE]["info"]["video.codec"] == F.VIDEO_CODECS[codec].name
    feats = meta["features"]
    for key in (F.STATE, F.ACTION, F.JOINT_STEP):
        assert feats[key]["names"] == list(JOINT_NAMES) and meta["shapes"][key] == [15]
    assert meta["shapes"][F.IMAGE] == [160, 320, 3]
    assert meta["hiro"]["label_rule"] == rule.to_dict()
    assert meta["tasks"] == ["cup"] * lengths[0] + ["ball"] * lengths[1]
    assert meta["task_table"] == ["cup", "ball"]
    assert meta["episodes"]["hiro/success"] == ["true", "true"]
    assert meta["episodes"]["hiro/operator"] == ["alice", "alice"]
    assert meta["episodes"]["hiro/calibration"] == ["offsets: [0.1, 0.2]\n"] * 2

    ep = loaded["episode_index"]
    errors: list[tuple[float, float]] = []
    max_mae, min_psnr = CODEC_ERROR[codec]
    for e, w in enumerate(want):
        rows = ep == e
        assert (loaded["frame_index"][rows] == np.arange(lengths[e])).all()
        np.testing.assert_array_equal(loaded["timestamp"][rows], (np.arange(lengths[e]) / 15).astype(np.float32))
        for key, values in w.items():
            np.testing.assert_array_equal(loaded[key][rows], values, err_msg=key)
        for i, stamp in enumerate(w["stamp_ns"]):
            src = frames[int(stamp)].astype(np.float64)
            got = loaded["images_uint8"][rows][i].transpose(1, 2, 0).astype(np.float64)
            mae = np.abs(got - src).mean()
            psnr = 10 * np.log10(255.0**2 / max(((got - src) ** 2).mean(), 1e-12))
            assert mae <= max_mae and psnr >= min_psnr, (codec, e, i, mae, psnr)
            errors.append((mae, psnr))
    print(
        f"{codec} codec error over {len(errors)} frames: mean abs error <= "
        f"{max(c[0] for c in errors):.2f} levels, PSNR >= {min(c[1] for c in errors):.1f} dB"
    )

    stats = meta["stats"]
    for key in (
        F.STATE,
        F.ACTION,
        F.JOINT_STEP,
        F.STAMP,
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
    ):
        recomputed = F.vector_stats(loaded[key].reshape(len(ep), -1))
        for name, value in recomputed.items():
            np.testing.assert_allclose(
                np.asarray(stats[key][name]).reshape(value.shape), value, rtol=1e-12, atol=0, err_msg=f"{key} {name}"
            )
    pixels = np.stack([frames[int(s)] for w in want for s in w["stamp_ns"]]).reshape(-1, 3)
    source = F.vector_stats(pixels.astype(np.float64) / 255.0)
    decoded = F.vector_stats(loaded["images_uint8"].transpose(0, 2, 3, 1).reshape(-1, 3) / 255.0)
    for name in ("min", "max", "mean", "std", "q01", "q10", "q50", "q90", "q99"):
        got = np.asarray(stats[F.IMAGE][name]).reshape(3)
        # exact but for summation order (a histogram here, millions of pixels in numpy)
        np.testing.assert_allclose(got, source[name], rtol=1e-9, atol=0, err_msg=name)
    for name in ("mean", "std"):  # the stored image stats describe the decoded video too
        got = np.asarray(stats[F.IMAGE][name]).reshape(3)
        np.testing.assert_allclose(got, decoded[name], rtol=0, atol=max_mae / 255)
    assert stats[F.IMAGE]["count"] == [sum(lengths)]
