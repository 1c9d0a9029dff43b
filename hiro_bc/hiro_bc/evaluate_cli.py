"""``evaluate`` (``ros2 run hiro_bc evaluate``): offline scores of a checkpoint on held-out episodes.

    evaluate --checkpoint RUN/best.pt --data DIR [DIR ...] [--split val|all] [--threshold 0.5]
             [--json OUT.json] [--cache-dir DIR] [--device cpu|cuda]

``--split val`` (default) scores the validation episodes recorded in the checkpoint (found by
their "<session>/<episode>" key under --data); ``--split all`` scores every successful episode
under --data (for a separately recorded test set).  Labels use the checkpoint's label rule.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from hiro_bc.checkpoint import load_model
from hiro_bc.dataset import build_dataset, select_episodes
from hiro_bc.errors import BcError, DatasetError
from hiro_bc.metrics import format_table
from hiro_bc.train_cli import DEFAULT_CACHE
from hiro_bc.training import evaluate_frames


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="evaluate", description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--data", type=Path, nargs="+", required=True)
    p.add_argument("--split", choices=("val", "all"), default="val")
    p.add_argument("--threshold", type=float, default=0.5)
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    p.add_argument("--cache-dir", type=Path, default=DEFAULT_CACHE)
    p.add_argument("--json", type=Path, help="also write the scores here")
    args = p.parse_args(argv)
    try:
        model, ckpt = load_model(args.checkpoint, args.device)
        infos = select_episodes(args.data, success=("true", "unknown"))
        if args.split == "val":
            wanted = set(ckpt.meta.get("val_episodes", []))
            if not wanted:
                raise DatasetError(f"{args.checkpoint} records no validation episodes; use --split all")
            infos = [i for i in infos if i.key in wanted]
            missing = wanted - {i.key for i in infos}
            if missing:
                raise DatasetError(f"validation episodes not found under --data: {sorted(missing)}")
        dataset = build_dataset(infos, ckpt.label_rule, args.cache_dir)
        idx = np.arange(len(dataset))
        loss, metrics, _ = evaluate_frames(
            model, dataset, idx, ckpt.model_config, args.device, threshold=args.threshold
        )
    except (BcError, ValueError) as err:
        print(f"evaluate: {err}", file=sys.stderr)
        return 1
    print(f"{len(dataset)} frames of {len(dataset.episodes)} episodes; loss {loss:.4f}")
    print(format_table(metrics))
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "checkpoint": str(args.checkpoint),
                    "episodes": [e["key"] for e in dataset.episodes],
                    "frames": len(dataset),
                    "loss": loss,
                    "threshold": args.threshold,
                    **{k: [float(x) for x in v] for k, v in metrics.items()},
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
