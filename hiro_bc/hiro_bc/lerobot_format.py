"""The LeRobot dataset layout (codebase version v3.0) as the export writes it (pure).

What the ``lerobot-dataset`` package's ``LeRobotDataset`` reads from a local folder::

    meta/info.json                                     # version, fps, features, paths, totals
    meta/stats.json                                    # per-feature statistics, all frames
    meta/tasks.parquet                                 # task text (pandas index) -> task_index
    meta/episodes/chunk-000/file-000.parquet           # one row per episode (offsets, stats)
    data/chunk-000/file-000.parquet                    # one row per frame
    videos/observation.images.hand/chunk-CCC/file-FFF.mp4   # one file per episode here

Features (``FEATURES_DOC`` below is stored in ``info.json["hiro"]`` so the rules travel with
the data): ``observation.state`` the 15 joint positions (radians, canonical order) at the
frame's stamp; ``action`` the demonstrated positions ``label_rule.horizon_s`` later (the goal
the step labels are derived from); ``action.joint_step`` the 15 step labels of ``label_rule``
(0/1); ``stamp_ns`` the camera frame's stamp; the LeRobot defaults ``timestamp`` (frame_index /
fps, the video's presentation time), ``frame_index``, ``episode_index``, ``index``,
``task_index``.  Statistics are exact (quantiles by ``numpy.quantile``'s linear rule; images
per channel over every pixel of every frame, scaled to [0, 1], from 256-bin histograms).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from hiro_bc.labels import LabelRule
from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS

CODEBASE_VERSION: Final = "v3.0"
ROBOT_TYPE: Final = "hiro_hand"
CHUNKS_SIZE: Final = 1000  # files per chunk folder (LeRobot's default)
DATA_PATH: Final = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH: Final = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH: Final = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH: Final = "meta/tasks.parquet"

STATE: Final = "observation.state"
IMAGE: Final = "observation.images.hand"
ACTION: Final = "action"
JOINT_STEP: Final = "action.joint_step"
STAMP: Final = "stamp_ns"
QUANTILES: Final = (0.01, 0.10, 0.50, 0.90, 0.99)


@dataclass(frozen=True)
class VideoCodec:
    """How the camera is encoded: the FFmpeg encoder, its options, the codec's name in
    ``info.json`` (what ``get_video_info`` reports), 4:2:0 chroma."""

    encoder: str
    options: dict[str, str]
    name: str
    pix_fmt: str = "yuv420p"


# Both are codecs LeRobot accepts; a key frame every 2 frames (LeRobot's choice) so that random
# access decodes at most one extra frame.  h264 is the default: at 160x320 x264's fastest preset
# encodes ~3x faster than SVT-AV1's (docs/design.md "LeRobot export"); AV1 (LeRobot's own
# default, CRF 30; SVT-AV1 3.x's fastest preset is 10) makes files ~3x smaller.
VIDEO_CODECS: Final = {
    "h264": VideoCodec("libx264", {"g": "2", "crf": "23", "preset": "ultrafast"}, "h264"),
    "libsvtav1": VideoCodec("libsvtav1", {"g": "2", "crf": "30", "preset": "10"}, "av1"),
}
DEFAULT_VIDEO_CODEC: Final = "h264"

FEATURES_DOC: Final = {
    STATE: "joint positions (rad, canonical order) linearly interpolated at the frame stamp",
    ACTION: "demonstrated joint positions (rad) at stamp + label_rule.horizon_s, held at the end",
    JOINT_STEP: "per-joint step labels of label_rule (1: raise the target by step_rad now)",
    STAMP: "header stamp of the camera frame (ns; the bag's receive time where it is zero)",
    "timestamp": "frame_index / fps: the frame's presentation time in the episode's video",
}


def video_file_index(episode: int) -> tuple[int, int]:
    """``(chunk_index, file_index)`` of an episode's video (one file per episode)."""
    return divmod(episode, CHUNKS_SIZE)


def features(height: int, width: int, fps: int, codec: VideoCodec) -> dict[str, dict[str, Any]]:
    """The ``info.json`` features (dtype, shape, names; the video's ``info``)."""
    joints = list(JOINT_NAMES)
    scalar = {"shape": [1], "names": None}
    return {
        STATE: {"dtype": "float32", "shape": [NUM_JOINTS], "names": joints},
        ACTION: {"dtype": "float32", "shape": [NUM_JOINTS], "names": joints},
        JOINT_STEP: {"dtype": "float32", "shape": [NUM_JOINTS], "names": joints},
        IMAGE: {
            "dtype": "video",
            "shape": [height, width, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": height,
                "video.width": width,
                "video.codec": codec.name,
                "video.pix_fmt": codec.pix_fmt,
                "video.is_depth_map": False,
                "video.fps": fps,
                "video.channels": 3,
                "has_audio": False,
            },
        },
        STAMP: {"dtype": "int64", **scalar},
        "timestamp": {"dtype": "float32", **scalar},
        "frame_index": {"dtype": "int64", **scalar},
        "episode_index": {"dtype": "int64", **scalar},
        "index": {"dtype": "int64", **scalar},
        "task_index": {"dtype": "int64", **scalar},
    }


def info_json(
    *,
    fps: int,
    height: int,
    width: int,
    episodes: int,
    frames: int,
    tasks: int,
    rule: LabelRule,
    camera_rate_hz: float,
    codec: VideoCodec,
) -> dict[str, Any]:
    """``meta/info.json``; ``hiro`` carries the label rule and what each feature means."""
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": ROBOT_TYPE,
        "total_episodes": episodes,
        "total_frames": frames,
        "total_tasks": tasks,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": f"0:{episodes}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH,
        "features": features(height, width, fps, codec),
        "hiro": {"label_rule": rule.to_dict(), "camera_rate_hz": camera_rate_hz, "features": FEATURES_DOC},
    }


# --------------------------------------------------------------------------------------------
# Statistics.


def vector_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """Stats of ``(N, D)`` values over axis 0 (float64 results, ``count`` shape (1,))."""
    v = np.asarray(values, dtype=np.float64).reshape(values.shape[0], -1)
    out = {
        "min": v.min(axis=0),
        "max": v.max(axis=0),
        "mean": v.mean(axis=0),
        "std": v.std(axis=0),
        "count": np.array([v.shape[0]]),
    }
    for q in QUANTILES:
        out[quantile_key(q)] = np.quantile(v, q, axis=0)
    return out


def quantile_key(q: float) -> str:
    return f"q{round(q * 100):02d}"


@dataclass
class ImageStats:
    """Per-channel statistics of uint8 RGB frames, accumulated as 256-bin histograms."""

    frames: int = 0
    hist: np.ndarray = field(default_factory=lambda: np.zeros((3, 256), dtype=np.int64))

    def add(self, rgb: np.ndarray) -> None:
        """Count one ``(H, W, 3)`` uint8 frame."""
        import cv2

        # OpenCV's histogram is ~7x faster than bincount over a strided channel; its float32
        # counts are exact below 2**24 pixels a frame.
        exact = rgb.shape[0] * rgb.shape[1] < 1 << 24
        for c in range(3):
            self.hist[c] += (
                cv2.calcHist([rgb], [c], None, [256], [0, 256]).ravel().astype(np.int64)
                if exact
                else np.bincount(rgb[:, :, c].ravel(), minlength=256)
            )
        self.frames += 1

    def merge(self, other: ImageStats) -> None:
        self.hist += other.hist
        self.frames += other.frames

    def stats(self) -> dict[str, np.ndarray]:
        """min/max/mean/std/quantiles per channel, values / 255, shaped ``(3, 1, 1)``."""
        levels = np.arange(256, dtype=np.float64) / 255.0
        n = self.hist.sum(axis=1).astype(np.float64)
        mean = (self.hist * levels).sum(axis=1) / n
        var = (self.hist * (levels[None, :] - mean[:, None]) ** 2).sum(axis=1) / n
        nonzero = [np.flatnonzero(h) for h in self.hist]
        out = {
            "min": np.array([levels[z[0]] for z in nonzero]),
            "max": np.array([levels[z[-1]] for z in nonzero]),
            "mean": mean,
            "std": np.sqrt(var),
        }
        for q in QUANTILES:
            out[quantile_key(q)] = np.array([_hist_quantile(h, q) / 255.0 for h in self.hist])
        shaped = {k: v.reshape(3, 1, 1) for k, v in out.items()}
        shaped["count"] = np.array([self.frames])
        return shaped


def _hist_quantile(hist: np.ndarray, q: float) -> float:
    """``numpy.quantile`` (linear) of the samples a histogram of values 0..255 counts."""
    pos = q * (int(hist.sum()) - 1)
    lo, frac = int(np.floor(pos)), pos - np.floor(pos)
    cum = np.cumsum(hist)
    v_lo = int(np.searchsorted(cum, lo + 1))
    v_hi = int(np.searchsorted(cum, lo + 2)) if frac > 0 else v_lo
    return float(v_lo + frac * (v_hi - v_lo))


def to_json_stats(stats: dict[str, dict[str, np.ndarray]]) -> dict[str, dict[str, Any]]:
    return {key: {name: np.asarray(v).tolist() for name, v in s.items()} for key, s in stats.items()}


def flat_stats_row(stats: dict[str, dict[str, np.ndarray]]) -> dict[str, Any]:
    """``stats/<feature>/<stat>`` columns of an episode row (LeRobot's flattened layout)."""
    return {f"stats/{key}/{name}": np.asarray(v).tolist() for key, s in stats.items() for name, v in s.items()}


# --------------------------------------------------------------------------------------------
# The tasks table: pandas reads the index back from the schema's "pandas" metadata.


def tasks_pandas_metadata() -> bytes:
    """The ``pandas`` schema metadata of a table indexed by ``task`` with column ``task_index``."""
    columns = [
        {
            "name": "task_index",
            "field_name": "task_index",
            "pandas_type": "int64",
            "numpy_type": "int64",
            "metadata": None,
        },
        {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
    ]
    meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": columns,
        "creator": {"library": "pyarrow", "version": ""},
        "pandas_version": "2.2.0",
    }
    return json.dumps(meta).encode()


def task_indices(tasks: Sequence[str]) -> dict[str, int]:
    """Task text -> task_index, in order of first appearance."""
    out: dict[str, int] = {}
    for task in tasks:
        out.setdefault(task, len(out))
    return out
