"""Checkpoints that carry their configuration, and loading that is safe for untrusted files.

A checkpoint is a ``torch.save`` of a plain dict::

    {"format": "hiro_bc.checkpoint", "version": 1,
     "meta_json": "<JSON text>",                 # model config, preprocessing constants,
                                                 # label rule, dataset fingerprint, split,
                                                 # train config, epoch, history
     "model_state": {name: tensor},
     "optimizer_state": {...} | None}

It is read back with ``torch.load(weights_only=True)``: the unpickler only builds tensors and
plain containers, so a file that tries to run code is refused (CheckpointError) instead of
executing it.  The configuration is JSON text, never pickled objects.

What loads a checkpoint also refuses one it cannot use as it is: other preprocessing constants
(``preprocessing.require_same``), another action (``require_action``: the policy raises a joint
by ``JointStep.STEP_RAD`` per step, so a model whose labels meant steps of another size would
command other motions), a checkpoint of the other action mode where the mode is fixed
(``require_action_mode``: binary +1 steps vs ternary -1/0/+1 steps), and, for
``train --resume``, another model or label rule (``require_resumable``).  Checkpoints from
before the action mode carry none and are binary.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from hiro_bc import preprocessing
from hiro_bc.errors import CheckpointError
from hiro_bc.labels import LabelRule
from hiro_bc.model import BcNet, ModelConfig, build_model
from hiro_msgs_py.joints import JOINT_STEP_RAD

FORMAT = "hiro_bc.checkpoint"
VERSION = 1
REQUIRED_META = ("model", "preprocessing", "label_rule", "dataset_fingerprint")


@dataclass(frozen=True)
class Checkpoint:
    meta: dict[str, Any]
    model_state: dict[str, torch.Tensor]
    optimizer_state: dict[str, Any] | None

    @property
    def model_config(self) -> ModelConfig:
        return ModelConfig.from_dict(self.meta["model"])

    @property
    def label_rule(self) -> LabelRule:
        return LabelRule.from_dict(self.meta["label_rule"])


def make_meta(model_cfg: ModelConfig, rule: LabelRule, dataset_fingerprint: str, **extra: Any) -> dict[str, Any]:
    """The JSON-able metadata of a checkpoint (``extra``: split, train config, epoch, history)."""
    meta = {
        "model": model_cfg.to_dict(),
        "preprocessing": dict(preprocessing.PREPROCESSING),
        "label_rule": rule.to_dict(),
        "dataset_fingerprint": dataset_fingerprint,
        **extra,
    }
    json.dumps(meta)  # fail here, not at load time, if something is not plain data
    return meta


def save_checkpoint(
    path: Path, model: torch.nn.Module, meta: dict[str, Any], optimizer: torch.optim.Optimizer | None = None
) -> Path:
    """Write atomically (temporary file + rename) so a crash never leaves half a checkpoint."""
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise CheckpointError(f"checkpoint meta lacks {missing}")
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "meta_json": json.dumps(meta),
        "model_state": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "optimizer_state": optimizer.state_dict() if optimizer is not None else None,
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: Path) -> Checkpoint:
    """Load safely (weights only); CheckpointError for unreadable, unsafe or malformed files."""
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError as err:
        raise CheckpointError(f"{path}: no such checkpoint") from err
    except Exception as err:  # UnpicklingError for unsafe content, others for corrupt files
        raise CheckpointError(
            f"{path}: refused to load ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})"
        ) from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a hiro_bc checkpoint")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint version {payload.get('version')} != {VERSION}")
    try:
        meta = json.loads(payload["meta_json"])
        state = payload["model_state"]
    except (KeyError, TypeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{path}: malformed checkpoint ({err})") from err
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path}: checkpoint meta is not a mapping")
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing or not isinstance(state, dict):
        raise CheckpointError(f"{path}: checkpoint meta lacks {missing}")
    try:
        model_cfg = ModelConfig.from_dict(meta["model"])
        rule = LabelRule.from_dict(meta["label_rule"])
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"{path}: malformed model config or label rule ({err!r})") from err
    if model_cfg.action != rule.action:
        raise CheckpointError(f"{path}: malformed: a {model_cfg.action} head trained on {rule.action} labels")
    bad = [
        k
        for k, v in state.items()
        if not isinstance(v, torch.Tensor) or (v.is_floating_point() and not torch.isfinite(v).all())
    ]
    if bad:
        raise CheckpointError(f"{path}: non-finite or non-tensor weights in {bad[:5]}")
    return Checkpoint(meta=meta, model_state=state, optimizer_state=payload.get("optimizer_state"))


def require_action(ckpt: Checkpoint, path: Path) -> None:
    """CheckpointError unless the checkpoint's steps are the ``JOINT_STEP_RAD`` steps that
    ``joint_step`` carries (its label rule's ``step_rad``)."""
    step = ckpt.label_rule.step_rad
    if abs(step - JOINT_STEP_RAD) > 1e-12:
        raise CheckpointError(
            f"{path}: trained on steps of {step!r} rad; joint_step raises a "
            f"joint by {JOINT_STEP_RAD!r} rad (1 degree): refusing it"
        )


def action_mode(ckpt: Checkpoint) -> str:
    """``"binary"`` or ``"ternary"``: what the checkpoint's steps mean."""
    return ckpt.model_config.action


def require_action_mode(ckpt: Checkpoint, expected: str, path: Path) -> None:
    """CheckpointError unless the checkpoint's action mode is ``expected`` (empty: any)."""
    if expected and action_mode(ckpt) != expected:
        raise CheckpointError(
            f"{path}: a {action_mode(ckpt)}-mode checkpoint where {expected} mode is fixed "
            f"({'-1/0/+1' if action_mode(ckpt) == 'ternary' else '+1-only'} steps per joint "
            f"and frame): refusing it"
        )


def require_resumable(path: Path, model_cfg: ModelConfig, rule: LabelRule) -> Checkpoint:
    """Load ``path`` for ``train --resume``: CheckpointError (PreprocessingMismatch) unless its
    preprocessing, model config and label rule are the ones this run trains with."""
    ckpt = load_checkpoint(path)
    preprocessing.require_same(ckpt.meta["preprocessing"])
    require_action_mode(ckpt, model_cfg.action, path)
    if ckpt.model_config != model_cfg:
        raise CheckpointError(
            f"{path}: model config {ckpt.meta['model']} != this run's {model_cfg.to_dict()}; refusing to resume"
        )
    if ckpt.label_rule != rule:
        raise CheckpointError(
            f"{path}: label rule {ckpt.meta['label_rule']} != this run's {rule.to_dict()}; refusing to resume"
        )
    return ckpt


def load_model(path: Path, device: str = "cpu", action: str = "") -> tuple[BcNet, Checkpoint]:
    """Load a checkpoint, refuse other preprocessing, another action or (``action`` given)
    another action mode, rebuild the network in eval mode."""
    ckpt = load_checkpoint(path)
    preprocessing.require_same(ckpt.meta["preprocessing"])
    require_action(ckpt, Path(path))
    require_action_mode(ckpt, action, Path(path))
    try:
        model = build_model(ckpt.model_config)
        model.load_state_dict(ckpt.model_state, strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"{path}: weights do not fit the stored model config ({err})") from err
    return model.to(device).eval(), ckpt
