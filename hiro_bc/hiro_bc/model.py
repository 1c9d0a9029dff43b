"""The behaviour-cloning CNN (paper, Table "Parameters of the Behavior Cloning algorithm").

``paper``    3 convolutions and 3 dense layers, ReLU, 15 outputs (the table): conv 24/36/48,
             5x5, stride 2; dense 50/10/15.
``pilotnet`` the authors' published variant (PilotNet-like): conv 24 (5x5 s2, ReLU),
             36 and 48 (5x5 s2, batch norm, ReLU), 64 (3x3, ReLU), dropout; dense 50 (ReLU,
             batch norm), dropout, 10 (ReLU, batch norm), 15.
Input ``(N, 3, 160, 320)`` float32 (``preprocessing.preprocess``).

``action="binary"`` (the paper's): output ``(N, 15)`` logits (``loss="bce"``) or raw scores
regressed onto 0/1 (``loss="mse"``, the authors' loss); a joint steps (+1) where the
probability reaches the threshold.
``action="ternary"``: output ``(N, 45)``, viewed ``(N, 15, 3)`` as scores of the classes
(-1, 0, +1) per joint: softmax cross-entropy (``loss="bce"``, its 3-class form) or raw scores
regressed onto the one-hot class (``loss="mse"``); a joint takes its arg-max class.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import torch
from torch import nn

from hiro_bc import preprocessing
from hiro_bc.labels import ACTION_MODES, ActionMode
from hiro_msgs_py.joints import NUM_JOINTS

Arch = Literal["paper", "pilotnet"]
Loss = Literal["bce", "mse"]
TERNARY_CLASSES = (-1, 0, 1)
"""The ternary head's classes per joint, in output order."""


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild the network; stored (as plain data) in checkpoints."""

    arch: Arch = "pilotnet"
    loss: Loss = "bce"
    dropout: float = 0.5
    num_outputs: int = NUM_JOINTS
    input_height: int = preprocessing.INPUT_HEIGHT
    input_width: int = preprocessing.INPUT_WIDTH
    action: ActionMode = "binary"

    def __post_init__(self) -> None:
        if self.action not in ACTION_MODES:
            raise ValueError(f"action must be one of {ACTION_MODES}, got {self.action!r}")
        if self.arch not in ("paper", "pilotnet"):
            raise ValueError(f"arch must be 'paper' or 'pilotnet', got {self.arch!r}")
        if self.loss not in ("bce", "mse"):
            raise ValueError(f"loss must be 'bce' or 'mse', got {self.loss!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        if self.num_outputs != NUM_JOINTS:
            raise ValueError(f"num_outputs must be {NUM_JOINTS}, got {self.num_outputs}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelConfig:
        fields = {k: data[k] for k in ("arch", "loss", "dropout", "num_outputs", "input_height", "input_width")}
        return cls(**fields, action=data.get("action", "binary"))  # older checkpoints: binary

    @property
    def head_outputs(self) -> int:
        """Units of the last layer: one per joint, or one per joint and ternary class."""
        return self.num_outputs * (len(TERNARY_CLASSES) if self.action == "ternary" else 1)


def _features(cfg: ModelConfig) -> nn.Sequential:
    if cfg.arch == "paper":
        return nn.Sequential(
            nn.Conv2d(3, 24, 5, stride=2),
            nn.ReLU(),
            nn.Conv2d(24, 36, 5, stride=2),
            nn.ReLU(),
            nn.Conv2d(36, 48, 5, stride=2),
            nn.ReLU(),
            nn.Flatten(),
        )
    return nn.Sequential(
        nn.Conv2d(3, 24, 5, stride=2),
        nn.ReLU(),
        nn.Conv2d(24, 36, 5, stride=2),
        nn.BatchNorm2d(36),
        nn.ReLU(),
        nn.Conv2d(36, 48, 5, stride=2),
        nn.BatchNorm2d(48),
        nn.ReLU(),
        nn.Conv2d(48, 64, 3),
        nn.ReLU(),
        nn.Dropout(cfg.dropout),
        nn.Flatten(),
    )


class BcNet(nn.Module):
    """``(N, 3, H, W)`` -> ``(N, 15)`` (binary) or ``(N, 45)`` (ternary)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.features = _features(cfg)
        with torch.no_grad():
            n_flat = self.features(torch.zeros(1, 3, cfg.input_height, cfg.input_width)).shape[1]
        if cfg.arch == "paper":
            self.head = nn.Sequential(
                nn.Linear(n_flat, 50), nn.ReLU(), nn.Linear(50, 10), nn.ReLU(), nn.Linear(10, cfg.head_outputs)
            )
        else:  # Keras order of the authors' code: Dense(relu) then BatchNorm
            self.head = nn.Sequential(
                nn.Linear(n_flat, 50),
                nn.ReLU(),
                nn.BatchNorm1d(50),
                nn.Dropout(cfg.dropout),
                nn.Linear(50, 10),
                nn.ReLU(),
                nn.BatchNorm1d(10),
                nn.Linear(10, cfg.head_outputs),
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.head(self.features(x))
        return out


def build_model(cfg: ModelConfig) -> BcNet:
    return BcNet(cfg)


def probabilities(outputs: torch.Tensor, loss: Loss) -> torch.Tensor:
    """Binary mode: per-joint step probability in [0, 1]: sigmoid of logits, or MSE scores clipped."""
    return torch.sigmoid(outputs) if loss == "bce" else outputs.clamp(0.0, 1.0)


def class_scores(outputs: torch.Tensor) -> torch.Tensor:
    """Ternary mode: ``(N, 45)`` -> ``(N, 15, 3)`` scores of the classes -1, 0, +1."""
    return outputs.view(outputs.shape[0], -1, len(TERNARY_CLASSES))


def decide(outputs: torch.Tensor, cfg: ModelConfig, threshold: float = 0.5) -> tuple[torch.Tensor, torch.Tensor]:
    """``(steps (N, 15) int8 in -1/0/+1, probabilities)`` of the network's outputs.

    Binary: a step (+1) where the probability reaches ``threshold``; probabilities ``(N, 15)``.
    Ternary: each joint's arg-max class; probabilities ``(N, 15, 3)`` (softmax for ``bce``,
    the clipped scores for ``mse``)."""
    if cfg.action == "binary":
        p = probabilities(outputs, cfg.loss)
        return (p >= threshold).to(torch.int8), p
    scores = class_scores(outputs)
    p = torch.softmax(scores, dim=2) if cfg.loss == "bce" else scores.clamp(0.0, 1.0)
    return (scores.argmax(dim=2) - 1).to(torch.int8), p


class TernaryLoss(nn.Module):
    """Loss of the ternary head against labels ``(N, 15)`` in -1/0/+1 (as floats): 3-class
    cross-entropy per joint (``bce``) or MSE onto the one-hot class (``mse``)."""

    def __init__(self, loss: Loss) -> None:
        super().__init__()
        self.loss = loss

    def forward(self, outputs: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        scores = class_scores(outputs)
        target = (labels.round().long() + 1).clamp(0, len(TERNARY_CLASSES) - 1)
        if self.loss == "bce":
            out: torch.Tensor = nn.functional.cross_entropy(scores.permute(0, 2, 1), target)
            return out
        onehot = nn.functional.one_hot(target, len(TERNARY_CLASSES)).to(scores.dtype)
        out = nn.functional.mse_loss(scores, onehot)
        return out


def loss_function(loss: Loss, action: ActionMode = "binary") -> nn.Module:
    if action == "ternary":
        return TernaryLoss(loss)
    return nn.BCEWithLogitsLoss() if loss == "bce" else nn.MSELoss()
