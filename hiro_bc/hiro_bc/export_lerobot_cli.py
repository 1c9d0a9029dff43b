"""``export_lerobot`` (``ros2 run hiro_bc export_lerobot``): recorded episodes -> a LeRobot dataset.

    export_lerobot --data DIR [DIR ...] --out DATASET_DIR [--task cup] [--include-failed]
                   [--include-unknown] [--label-rule tracking|lookahead] [--horizon-s 0.0667]
                   [--vcodec h264|libsvtav1] [--no-progress]

``--data``: sessions, episode bags, or folders of sessions.  Writes one LeRobot dataset
(codebase version v3.0, what ``lerobot-dataset`` reads) at DATASET_DIR, which must not exist.
Successful episodes only unless asked; ``--task`` keeps only that task (repeatable).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hiro_bc.dataset import select_episodes
from hiro_bc.errors import BcError
from hiro_bc.labels import LabelRule
from hiro_bc.lerobot_export import export
from hiro_bc.lerobot_format import CODEBASE_VERSION, DEFAULT_VIDEO_CODEC, VIDEO_CODECS


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="export_lerobot",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True, help="dataset folder to create")
    p.add_argument(
        "--data", type=Path, nargs="+", required=True, help="session folders, episode bags, or folders of sessions"
    )
    p.add_argument("--task", action="append", default=[], help="keep only this task (repeatable)")
    p.add_argument("--include-failed", action="store_true", help="also export failed episodes")
    p.add_argument("--include-unknown", action="store_true", help="also export episodes whose outcome was not labelled")
    p.add_argument("--label-rule", choices=("tracking", "lookahead"), default=LabelRule().kind)
    p.add_argument("--horizon-s", type=float, default=LabelRule().horizon_s, help="label and action horizon (s)")
    p.add_argument(
        "--vcodec",
        choices=sorted(VIDEO_CODECS),
        default=DEFAULT_VIDEO_CODEC,
        help="camera video codec (both read by LeRobot; AV1 files are ~3x smaller)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    success = ("true",) + (("false",) if args.include_failed else ()) + (("unknown",) if args.include_unknown else ())
    try:
        rule = LabelRule(kind=args.label_rule, horizon_s=args.horizon_s)
        infos = select_episodes(args.data, tasks=tuple(args.task), success=success)
        result = export(infos, args.out, rule=rule, vcodec=args.vcodec, progress=not args.no_progress)
    except (BcError, ValueError) as err:
        print(f"export_lerobot: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("export_lerobot: interrupted; nothing was written", file=sys.stderr)
        return 130
    print(
        f"LeRobot dataset {CODEBASE_VERSION} at {result.path}: {len(result.episodes)} episodes, "
        f"{result.frames} frames at {result.fps} fps"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
