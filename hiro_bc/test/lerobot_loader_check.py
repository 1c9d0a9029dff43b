"""Load an exported dataset with the ``lerobot-dataset`` package's ``LeRobotDataset`` (offline).

Run by the export tests with the interpreter of ``.venv-lerobot`` (tools/setup_lerobot.sh),
never imported by the suite:  ``python lerobot_loader_check.py DATASET_DIR OUT.npz [...]``
(pairs).  Writes every item's tensors (``dataset[i]`` for all i) and the metadata LeRobot
parsed into OUT.npz (arrays) and OUT.json (summary, ``repr(dataset)``), for the test to compare
with the bags.

Two environment shims, both outside LeRobot's reading logic:

* PyPI's torchvision wheel is built against CUDA torch; with the CPU torch of this workspace
  its compiled operators do not load, and its import then fails registering fake kernels for
  ``torchvision::nms``/``qnms``.  Their schemas are declared first so that the Python package
  (``torchvision.transforms``, which LeRobot imports) loads; LeRobot never calls those ops.
* LeRobot decodes video with torchcodec (CUDA-linked on PyPI as well) or torchvision's
  ``VideoReader`` (gone from torchvision 0.28).  ``decode_video_frames`` is therefore replaced by
  a PyAV decoder with torchcodec's contract: frame index ``round(ts * fps)``, the loaded
  presentation time within ``tolerance_s`` of the query (assert), float32 ``(T, C, H, W)`` in
  [0, 1].  Everything else (metadata, parquet, episode offsets, ``from_timestamp``, tasks,
  ``__getitem__``) is LeRobot's own code.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import av  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

torch.library.define("torchvision::nms", "(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
torch.library.define("torchvision::qnms", "(Tensor qdets, Tensor qscores, float iou_threshold) -> Tensor")

from ledataset.datasets import lerobot_dataset  # noqa: E402
from ledataset.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

_decoded: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}


def decode_video_frames_pyav(
    video_path: Path | str, timestamps: list[float], tolerance_s: float, backend: str | None = None
) -> torch.Tensor:
    """torchcodec's contract (see the module docstring), decoding with PyAV."""
    del backend
    key = str(video_path)
    if key not in _decoded:
        with av.open(key) as container:
            stream = container.streams.video[0]
            frames, pts = [], []
            for frame in container.decode(stream):
                frames.append(frame.to_ndarray(format="rgb24"))
                pts.append(float(frame.pts * stream.time_base))
            _decoded.clear()
            _decoded[key] = (np.stack(frames), np.asarray(pts), float(stream.average_rate))
    frames, pts, fps = _decoded[key]
    idx = [min(max(round(ts * fps), 0), len(pts) - 1) for ts in timestamps]
    loaded = pts[idx]
    err = np.abs(np.asarray(timestamps) - loaded)
    assert (err < tolerance_s).all(), f"timestamps {timestamps} loaded at {loaded} ({video_path})"
    return torch.from_numpy(frames[idx]).permute(0, 3, 1, 2).float() / 255.0


def main(root: Path, out: Path) -> int:
    lerobot_dataset.decode_video_frames = decode_video_frames_pyav
    dataset = LeRobotDataset("local/hiro_export", root=root)
    items = [dataset[i] for i in range(len(dataset))]
    arrays = {
        key: torch.stack([it[key] for it in items]).numpy()
        for key in items[0]
        if isinstance(items[0][key], torch.Tensor)
    }
    arrays["images_uint8"] = np.round(arrays.pop("observation.images.hand") * 255).astype(np.uint8)
    meta = dataset.meta
    stats = {key: {name: np.asarray(v).tolist() for name, v in s.items()} for key, s in (meta.stats or {}).items()}
    episodes = meta.episodes.to_pandas().to_dict(orient="list")
    summary = {
        "repr": repr(dataset),
        "fps": dataset.fps,
        "num_episodes": dataset.num_episodes,
        "num_frames": dataset.num_frames,
        "features": dataset.features,
        "codebase_version": meta.info["codebase_version"],
        "hiro": meta.info.get("hiro"),
        "tasks": [it["task"] for it in items],
        "task_table": meta.tasks.index.tolist(),
        "stats": stats,
        "camera_keys": meta.camera_keys,
        "video_keys": meta.video_keys,
        "episodes": {
            k: [v if isinstance(v, (str, int, float)) else np.asarray(v).tolist() for v in vals]
            for k, vals in episodes.items()
        },
        "shapes": {k: list(v) for k, v in meta.shapes.items()},
    }
    np.savez(out, **arrays)
    out.with_suffix(".json").write_text(json.dumps(summary, default=str))
    print(summary["repr"])
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args or len(args) % 2:
        sys.exit("usage: lerobot_loader_check.py DATASET_DIR OUT.npz [DATASET_DIR OUT.npz ...]")
    sys.exit(max(main(Path(d), Path(o)) for d, o in zip(args[::2], args[1::2], strict=True)))
