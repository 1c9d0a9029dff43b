"""The training loop (pure: no ROS).  ``train_cli`` wraps it in the ``train`` executable.

Defaults are the paper's: batch 75, 45 steps per epoch, 45 epochs, Adam at 1e-3.  Each step
draws a batch of training frames uniformly with replacement (as the authors' generator does),
augments brightness, preprocesses and takes one optimiser step.  Validation runs once per
epoch over every frame of the validation episodes, without augmentation.

Randomness is seeded per epoch from ``(seed, epoch)`` (numpy for sampling and augmentation,
torch for dropout), so that a run resumed from epoch k's checkpoint continues exactly as the
uninterrupted run would have.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hiro_bc import checkpoint, preprocessing
from hiro_bc.dataset import FrameDataset, require_positive_labels
from hiro_bc.errors import CheckpointError, DatasetError
from hiro_bc.metrics import per_joint_metrics
from hiro_bc.model import TERNARY_CLASSES, ModelConfig, build_model, decide, loss_function


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 45
    steps_per_epoch: int = 45
    batch_size: int = 75
    lr: float = 1e-3
    seed: int = 0
    val_fraction: float = 0.2
    augment_probability: float = 0.5
    device: str = "cpu"
    threads: int = 0  # 0: leave torch's default
    val_batch_size: int = 75
    prior_bias: bool = True  # output bias from the training labels' per-joint rates (see below)

    def __post_init__(self) -> None:
        for name in ("epochs", "steps_per_epoch", "batch_size", "val_batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if not 0.0 <= self.augment_probability <= 1.0:
            raise ValueError(f"augment_probability must be in [0, 1], got {self.augment_probability}")
        if self.device not in ("cpu", "cuda"):
            raise ValueError(f"device must be 'cpu' or 'cuda', got {self.device!r}")
        if self.threads < 0:
            raise ValueError(f"threads must be >= 0, got {self.threads}")


@dataclass
class EpochRecord:
    epoch: int
    train_loss: float
    val_loss: float | None
    val_accuracy: list[float] | None = None
    val_f1: list[float] | None = None
    train_accuracy: float | None = None
    seconds: float = 0.0
    samples_per_s: float = 0.0


@dataclass
class TrainResult:
    history: list[EpochRecord] = field(default_factory=list)
    last_checkpoint: Path | None = None
    best_checkpoint: Path | None = None


def seed_epoch(seed: int, epoch: int) -> np.random.Generator:
    torch.manual_seed(seed * 100_003 + epoch)
    return np.random.default_rng([seed, epoch])


def load_batch(
    dataset: FrameDataset, idx: np.ndarray, rng: np.random.Generator | None, augment_probability: float
) -> tuple[np.ndarray, np.ndarray]:
    """Frames ``idx`` -> ``(x (B, 3, 160, 320) float32, y (B, 15) float32)``; augments if ``rng``."""
    order = np.argsort(idx, kind="stable")  # sorted reads are kinder to the memmap
    rgb = np.empty((len(idx), *dataset.frames.shape[1:]), dtype=np.uint8)
    rgb[order] = dataset.frames[idx[order]]
    if rng is not None and augment_probability > 0:
        rgb = preprocessing.augment_batch(rgb, rng, augment_probability)
    return preprocessing.preprocess_batch(rgb), dataset.labels[idx].astype(np.float32)


def draw_batch(
    dataset: FrameDataset, train_idx: np.ndarray, rng: np.random.Generator, cfg: TrainConfig
) -> tuple[np.ndarray, np.ndarray]:
    """One training batch: ``batch_size`` frames drawn with replacement, augmented, preprocessed."""
    idx = rng.choice(train_idx, size=cfg.batch_size, replace=True)
    return load_batch(dataset, idx, rng, cfg.augment_probability)


def train_step(
    model: torch.nn.Module, optimizer: torch.optim.Optimizer, loss_fn: torch.nn.Module, x: torch.Tensor, y: torch.Tensor
) -> tuple[float, torch.Tensor]:
    """One optimiser step; returns the loss and the (detached) outputs."""
    optimizer.zero_grad(set_to_none=True)
    out = model(x)
    loss = loss_fn(out, y)
    if not torch.isfinite(loss.detach()):
        raise ArithmeticError(f"training loss became {float(loss.detach())}")
    loss.backward()
    optimizer.step()
    return float(loss.detach()), out.detach()


def evaluate_frames(
    model: torch.nn.Module,
    dataset: FrameDataset,
    idx: np.ndarray,
    model_cfg: ModelConfig,
    device: str,
    batch_size: int = 75,
    threshold: float = 0.5,
) -> tuple[float, dict[str, np.ndarray], np.ndarray]:
    """Mean loss, per-joint metrics and probabilities ``(len(idx), 15)`` over frames ``idx``."""
    loss_fn = loss_function(model_cfg.loss, model_cfg.action)
    model.eval()
    total, probs, steps = 0.0, [], []
    with torch.inference_mode():
        for start in range(0, len(idx), batch_size):
            x, y = load_batch(dataset, idx[start : start + batch_size], None, 0.0)
            out = model(torch.from_numpy(x).to(device))
            yt = torch.from_numpy(y).to(device)
            total += float(loss_fn(out, yt)) * len(x)
            s, p = decide(out, model_cfg, threshold)
            probs.append(p.cpu().numpy())
            steps.append(s.cpu().numpy())
    n_joints = dataset.labels.shape[1]
    p_all = np.concatenate(probs) if probs else np.zeros((0, n_joints))
    s_all = np.concatenate(steps) if steps else np.zeros((0, n_joints), dtype=np.int8)
    return total / max(len(idx), 1), step_metrics(s_all, dataset.labels[idx]), p_all


def step_metrics(steps: np.ndarray, labels: np.ndarray) -> dict[str, np.ndarray]:
    """Per-joint metrics of predicted steps against labels (0/1 or -1/0/+1): precision,
    recall and F1 of "moves" (a step either way), accuracy of the exact class."""
    metrics = per_joint_metrics(steps != 0, labels != 0)
    metrics["accuracy"] = (
        (steps.astype(np.int8) == labels.astype(np.int8)).mean(axis=0) if len(labels) else np.ones(labels.shape[1])
    )
    return metrics


def save_history(history: list[EpochRecord], out_dir: Path) -> None:
    """``history.json``, ``history.csv`` and the loss curve ``loss.png`` in ``out_dir``."""
    rows = [asdict(r) for r in history]
    (out_dir / "history.json").write_text(json.dumps(rows, indent=1))
    with open(out_dir / "history.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["epoch", "train_loss", "val_loss", "val_mean_accuracy", "val_mean_f1", "seconds", "samples_per_s"])
        for r in history:
            w.writerow(
                [
                    r.epoch,
                    r.train_loss,
                    r.val_loss,
                    np.mean(r.val_accuracy) if r.val_accuracy else "",
                    np.mean(r.val_f1) if r.val_f1 else "",
                    r.seconds,
                    r.samples_per_s,
                ]
            )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    epochs = [r.epoch for r in history]
    ax.plot(epochs, [r.train_loss for r in history], marker="o", label="training")
    if any(r.val_loss is not None for r in history):
        ax.plot(epochs, [np.nan if r.val_loss is None else r.val_loss for r in history], marker="o", label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    ax.set_title("hiro_bc training loss")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "loss.png", dpi=100)
    plt.close(fig)


PRIOR_RATE_CLIP = 1e-3
"""Per-joint label rates are clipped into [PRIOR_RATE_CLIP, 1 - PRIOR_RATE_CLIP] for the prior."""


def set_prior_bias(model: torch.nn.Module, labels: np.ndarray, loss: str) -> np.ndarray:
    """Start the output layer at the training labels' per-joint rates: bias = logit(rate) for
    BCE (sigmoid(bias) = rate), bias = rate for MSE.  ``labels``: ``(N, 15)`` 0/1.  Returns the
    ``(15,)`` clipped rates.  Ternary head (labels -1/0/+1): per joint and class, bias =
    log(rate) for cross-entropy (softmax(bias) = rates), rate for MSE; returns ``(15, 3)``.

    Why: a joint that never steps in the demonstrations (say the MCP pitches of a hook grasp)
    otherwise starts at probability 0.5 and needs many steps to fall below the threshold; a short
    schedule leaves it stepping falsely in closed loop, which bends the grasp out of shape.
    """
    last = [m for m in model.modules() if isinstance(m, torch.nn.Linear)][-1]
    labels = np.asarray(labels)
    if last.out_features == labels.shape[1] * len(TERNARY_CLASSES):  # ternary: per-class rates
        rates = np.stack([(labels == c).mean(axis=0) for c in TERNARY_CLASSES], axis=1)
        rates = np.clip(rates, PRIOR_RATE_CLIP, 1.0 - PRIOR_RATE_CLIP)
        value = (np.log(rates) if loss == "bce" else rates).reshape(-1)
        ternary: np.ndarray = rates
        with torch.no_grad():
            last.bias.copy_(torch.as_tensor(value, dtype=last.bias.dtype))
        return ternary
    rates = np.clip(np.asarray(labels, dtype=np.float64).mean(axis=0), PRIOR_RATE_CLIP, 1.0 - PRIOR_RATE_CLIP)
    value = np.log(rates / (1.0 - rates)) if loss == "bce" else rates
    with torch.no_grad():
        last.bias.copy_(torch.as_tensor(value, dtype=last.bias.dtype))
    clipped: np.ndarray = rates
    return clipped


def train(
    dataset: FrameDataset,
    train_keys: list[str],
    val_keys: list[str],
    model_cfg: ModelConfig,
    cfg: TrainConfig,
    out_dir: Path,
    *,
    resume: Path | None = None,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> TrainResult:
    """Train, writing ``last.pt`` (each epoch), ``best.pt`` (lowest validation loss, or lowest
    training loss without validation), ``history.*`` and ``loss.png`` into ``out_dir``."""
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda asked for, but torch sees no CUDA device")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    train_idx = dataset.indices_of(set(train_keys))
    val_idx = dataset.indices_of(set(val_keys))
    if len(train_idx) == 0:
        raise DatasetError(f"no training frames (train episodes: {train_keys})")
    if dataset.rule.action != model_cfg.action:
        raise DatasetError(
            f"the dataset's labels are {dataset.rule.action} steps, the model's head is "
            f"{model_cfg.action}: build the dataset with the same action mode"
        )
    require_positive_labels(dataset, train_idx)

    seed_epoch(cfg.seed, 0)
    model = build_model(model_cfg)
    if cfg.prior_bias:
        set_prior_bias(model, dataset.labels[train_idx], model_cfg.loss)
    model = model.to(cfg.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    loss_fn = loss_function(model_cfg.loss, model_cfg.action)
    result = TrainResult()
    start_epoch = 1
    best = float("inf")
    if resume is not None:
        ckpt = checkpoint.load_checkpoint(resume)
        preprocessing.require_same(ckpt.meta["preprocessing"])
        if ckpt.meta["dataset_fingerprint"] != dataset.fingerprint:
            raise CheckpointError(
                f"{resume}: trained on dataset {ckpt.meta['dataset_fingerprint']}, "
                f"this dataset is {dataset.fingerprint}; refusing to resume"
            )
        if ckpt.meta["model"] != model_cfg.to_dict():
            raise CheckpointError(f"{resume}: model config {ckpt.meta['model']} != {model_cfg.to_dict()}")
        model.load_state_dict(ckpt.model_state)
        if ckpt.optimizer_state is not None:
            optimizer.load_state_dict(ckpt.optimizer_state)
        result.history = [EpochRecord(**r) for r in ckpt.meta.get("history", [])]
        start_epoch = int(ckpt.meta.get("epoch", 0)) + 1
        best = float(ckpt.meta.get("best_loss", float("inf")))
        log(f"resuming from {resume} at epoch {start_epoch}")

    def meta(epoch: int) -> dict[str, Any]:
        return checkpoint.make_meta(
            model_cfg,
            dataset.rule,
            dataset.fingerprint,
            epoch=epoch,
            train_config=asdict(cfg),
            train_episodes=train_keys,
            val_episodes=val_keys,
            history=[asdict(r) for r in result.history],
            best_loss=best,
            tasks=sorted({e["task"] for e in dataset.episodes}),
        )

    for epoch in range(start_epoch, cfg.epochs + 1):
        rng = seed_epoch(cfg.seed, epoch)
        model.train()
        t0 = time.perf_counter()
        losses, correct, seen = [], 0.0, 0
        steps = range(cfg.steps_per_epoch)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(steps, desc=f"epoch {epoch}/{cfg.epochs}", unit="step", leave=False)
            steps = bar
        for _ in steps:
            x, y = draw_batch(dataset, train_idx, rng, cfg)
            xt, yt = torch.from_numpy(x).to(cfg.device), torch.from_numpy(y).to(cfg.device)
            loss_value, out = train_step(model, optimizer, loss_fn, xt, yt)
            losses.append(loss_value)
            with torch.no_grad():
                pred, _ = decide(out, model_cfg)
                correct += float((pred.to(yt.dtype) == yt).float().sum())
                seen += yt.numel()
            if bar is not None:
                bar.set_postfix(loss=f"{losses[-1]:.4f}")
        train_s = time.perf_counter() - t0
        record = EpochRecord(
            epoch=epoch,
            train_loss=float(np.mean(losses)),
            val_loss=None,
            train_accuracy=correct / max(seen, 1),
            seconds=train_s,
            samples_per_s=cfg.batch_size * cfg.steps_per_epoch / train_s,
        )
        if len(val_idx):
            vloss, vm, _ = evaluate_frames(model, dataset, val_idx, model_cfg, cfg.device, cfg.val_batch_size)
            record.val_loss = vloss
            record.val_accuracy = accuracy = [float(v) for v in vm["accuracy"]]
            record.val_f1 = f1 = [float(v) for v in vm["f1"]]
            val_text = f" val_loss {vloss:.4f} val_acc {np.mean(accuracy):.3f} val_f1 {np.mean(f1):.3f}"
        else:
            val_text = ""
        result.history.append(record)
        score = record.val_loss if record.val_loss is not None else record.train_loss
        log(
            f"epoch {epoch}/{cfg.epochs} train_loss {record.train_loss:.4f}{val_text} "
            f"({record.samples_per_s:.1f} samples/s)"
        )
        if score < best:
            best = score
            result.best_checkpoint = checkpoint.save_checkpoint(out_dir / "best.pt", model, meta(epoch))
        result.last_checkpoint = checkpoint.save_checkpoint(out_dir / "last.pt", model, meta(epoch), optimizer)
        save_history(result.history, out_dir)
    return result
