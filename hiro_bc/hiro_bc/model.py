"""The behaviour-cloning CNN (paper, Table "Parameters of the Behavior Cloning algorithm").

``paper``    3 convolutions and 3 dense layers, ReLU, 15 outputs (the table): conv 24/36/48,
             5x5, stride 2; dense 50/10/15.
``pilotnet`` the authors' published variant (PilotNet-like): conv 24 (5x5 s2, ReLU),
             36 and 48 (5x5 s2, batch norm, ReLU), 64 (3x3, ReLU), dropout; dense 50 (ReLU,
             batch norm), dropout, 10 (ReLU, batch norm), 15.
Input ``(N, 3, 160, 320)`` float32 (``preprocessing.preprocess``), output ``(N, 15)`` logits
(``loss="bce"``) or raw scores regressed onto 0/1 (``loss="mse"``, the authors' loss).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import torch
from torch import nn

from hiro_bc import preprocessing
from hiro_msgs_py.joints import NUM_JOINTS

Arch = Literal["paper", "pilotnet"]
Loss = Literal["bce", "mse"]


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild the network; stored (as plain data) in checkpoints."""

    arch: Arch = "pilotnet"
    loss: Loss = "bce"
    dropout: float = 0.5
    num_outputs: int = NUM_JOINTS
    input_height: int = preprocessing.INPUT_HEIGHT
    input_width: int = preprocessing.INPUT_WIDTH

    def __post_init__(self) -> None:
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
        return cls(**{k: data[k] for k in ("arch", "loss", "dropout", "num_outputs", "input_height", "input_width")})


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
    """``(N, 3, H, W)`` -> ``(N, 15)``."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.features = _features(cfg)
        with torch.no_grad():
            n_flat = self.features(torch.zeros(1, 3, cfg.input_height, cfg.input_width)).shape[1]
        if cfg.arch == "paper":
            self.head = nn.Sequential(
                nn.Linear(n_flat, 50), nn.ReLU(), nn.Linear(50, 10), nn.ReLU(), nn.Linear(10, cfg.num_outputs)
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
                nn.Linear(10, cfg.num_outputs),
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.head(self.features(x))
        return out


def build_model(cfg: ModelConfig) -> BcNet:
    return BcNet(cfg)


def probabilities(outputs: torch.Tensor, loss: Loss) -> torch.Tensor:
    """Per-joint step probability in [0, 1]: sigmoid of logits, or MSE scores clipped."""
    return torch.sigmoid(outputs) if loss == "bce" else outputs.clamp(0.0, 1.0)


def loss_function(loss: Loss) -> nn.Module:
    return nn.BCEWithLogitsLoss() if loss == "bce" else nn.MSELoss()
