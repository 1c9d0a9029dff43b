"""The policy without ROS: a checkpoint, the shared preprocessing, thresholded steps, latency.

``BcPolicy.infer(rgb)`` runs ``preprocessing.preprocess`` and the network in inference mode and
returns the 15 steps (binary: +1/0; ternary: -1/0/+1) with their probabilities and timings.  It raises PolicyOutputError
when the network's output is not finite; construction raises PreprocessingMismatch when the
checkpoint was trained with other preprocessing constants.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hiro_bc import preprocessing
from hiro_bc.checkpoint import Checkpoint, load_model
from hiro_bc.errors import PolicyOutputError
from hiro_bc.model import decide


@dataclass(frozen=True)
class PolicyOutput:
    steps: np.ndarray  # (15,) bool (binary mode) or int8 in -1/0/+1 (ternary), canonical joint order
    probabilities: np.ndarray  # (15,) float32 in [0, 1]; ternary: (15, 3), classes -1/0/+1
    preprocess_ms: float
    inference_ms: float

    @property
    def latency_ms(self) -> float:
        return self.preprocess_ms + self.inference_ms


class BcPolicy:
    """A loaded checkpoint ready to map camera images to joint steps."""

    def __init__(
        self,
        checkpoint_path: str | Path,
        *,
        threshold: float = 0.5,
        device: str = "cpu",
        threads: int = 1,
        action_mode: str = "",
    ) -> None:
        """``action_mode`` "binary"/"ternary" refuses a checkpoint of the other mode
        (CheckpointError); empty accepts either.  ``threshold`` applies to binary mode."""
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {threshold}")
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        if device == "cuda" and not torch.cuda.is_available():
            raise ValueError("device 'cuda' asked for, but torch sees no CUDA device")
        torch.set_num_threads(threads)
        self.threshold = threshold
        self.device = device
        self.model, self.checkpoint = load_model(Path(checkpoint_path), device, action_mode)
        # channels-last convolutions are ~1.3x faster on one CPU thread here (bench_bc.py)
        self.model = self.model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        self._cfg = self.checkpoint.model_config
        self._input = np.empty((1, 3, preprocessing.INPUT_HEIGHT, preprocessing.INPUT_WIDTH), dtype=np.float32)
        # warm-up (first-call allocations); its output is not judged here, infer() judges
        with torch.inference_mode():
            self.model(self._tensor())

    def _tensor(self) -> torch.Tensor:
        x = torch.from_numpy(self._input).to(self.device)
        return x.contiguous(memory_format=torch.channels_last)

    @property
    def meta(self) -> dict[str, Any]:
        return self.checkpoint.meta

    def infer(self, rgb: np.ndarray) -> PolicyOutput:
        """``rgb`` ``(H, W, 3)`` uint8 -> steps; PolicyOutputError if the output is not finite."""
        t0 = time.perf_counter()
        preprocessing.preprocess(rgb, self._input[0])
        t1 = time.perf_counter()
        with torch.inference_mode():
            out = self.model(self._tensor())
            steps, prob_t = decide(out, self._cfg, self.threshold)
            prob = prob_t[0].cpu().numpy()
            raw = out[0].cpu().numpy()
        t2 = time.perf_counter()
        if not np.isfinite(raw).all():
            bad = np.flatnonzero(~np.isfinite(raw)).tolist()
            raise PolicyOutputError(f"network output is not finite at joints {bad}: {raw.tolist()}")
        return PolicyOutput(
            steps=steps[0].cpu().numpy().astype(bool if self._cfg.action == "binary" else np.int8),
            probabilities=prob,
            preprocess_ms=(t1 - t0) * 1e3,
            inference_ms=(t2 - t1) * 1e3,
        )


class LatencyWindow:
    """The last ``size`` latencies (ms) and their percentiles."""

    def __init__(self, size: int = 300) -> None:
        self._values: deque[float] = deque(maxlen=size)

    def add(self, ms: float) -> None:
        self._values.append(ms)

    def __len__(self) -> int:
        return len(self._values)

    def percentile(self, q: float) -> float:
        return float(np.percentile(np.fromiter(self._values, float), q)) if self._values else float("nan")


def describe(ckpt: Checkpoint) -> str:
    """One line about a checkpoint for logs."""
    m = ckpt.meta
    return (
        f"{m['model']['arch']}/{m['model']['loss']} {m['model'].get('action', 'binary')} epoch {m.get('epoch', '?')} "
        f"dataset {m['dataset_fingerprint']} tasks {m.get('tasks', [])}"
    )
