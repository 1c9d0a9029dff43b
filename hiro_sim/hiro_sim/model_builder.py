"""The generated model folder (pure) and its CLI, ``ros2 run hiro_sim generate_model``.

Files (MuJoCo Menagerie layout): ``hiro_hand.xml`` (the hand, ``hiro_sim.hand_mjcf``), the
two fragments it and the scenes include (``hiro_hand_body.xml``, ``hiro_hand_actuation.xml``)
and ``scene_<task>.xml`` per task of ``hiro_sim.tasks`` (``hiro_sim.scene_mjcf``).  Run
``ros2 run hiro_sim generate_model [--check]`` to regenerate (or check) the folder.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from hiro_kinematics.hand_model import HandModel, load_hand_model
from hiro_sim.hand_mjcf import SimPhysics, build_hand_xml, hand_fragments
from hiro_sim.scene_mjcf import build_scene_xml
from hiro_sim.tasks import TASKS


def model_files(hand: HandModel | None = None, physics: SimPhysics | None = None) -> dict[str, str]:
    """File name -> text of every generated model file."""
    hand = hand or load_hand_model()
    files = {"hiro_hand.xml": build_hand_xml(hand, physics, include=True), **hand_fragments(hand, physics)}
    for name in TASKS:
        files[f"scene_{name}.xml"] = build_scene_xml(name, hand, physics)
    return files


def write_model_folder(out_dir: Path, hand: HandModel | None = None, physics: SimPhysics | None = None) -> list[Path]:
    """Write the generated files into ``out_dir`` (created if needed); returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in model_files(hand, physics).items():
        path = out_dir / name
        path.write_text(text)
        paths.append(path)
    return paths


def stale_files(model_dir: Path, hand: HandModel | None = None, physics: SimPhysics | None = None) -> list[str]:
    """Names of generated files that are missing in ``model_dir`` or differ from a fresh build."""
    stale = []
    for name, text in model_files(hand, physics).items():
        path = model_dir / name
        if not path.is_file() or path.read_text() != text:
            stale.append(name)
    return stale


def source_model_dir() -> Path:
    """``hiro_sim/models/hiro_hand`` of the source tree (where the committed files live)."""
    return Path(__file__).resolve().parent.parent / "models" / "hiro_hand"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=source_model_dir(), help="model folder (default: the package's models/hiro_hand)"
    )
    parser.add_argument(
        "--check", action="store_true", help="only report files that differ from a fresh generation (exit 1)"
    )
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_files(args.out)
        for name in stale:
            print(f"stale: {args.out / name}")
        return 1 if stale else 0
    for path in write_model_folder(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
