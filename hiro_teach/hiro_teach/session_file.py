"""The session folder's ``session.yaml``: one entry per stopped or discarded episode (pure).

The recorder appends an entry when an episode ends; the file is rewritten whole through a
temporary file and a rename, so a crash leaves either the old or the new version.  A missing or
unreadable file starts a new one (the bags, not this index, are the record).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from hiro_teach import __version__

SESSION_FILE = "session.yaml"
"""The index's file name inside a session folder."""


def software_version() -> str:
    """``hiro_teach <version>, rosbags <version>`` for the bags' ``hiro.software_version``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        rosbags = version("rosbags")
    except PackageNotFoundError:
        rosbags = "?"
    return f"hiro_teach {__version__}, rosbags {rosbags}"


def record_episode(session_dir: Path, storage: str, entry: dict[str, Any], *, replaces: bool = False) -> None:
    """Append ``entry`` (a mapping with at least ``index``) to ``session_dir``'s index; with
    ``replaces`` an earlier entry of the same index goes (a discarded episode's index is reused).
    OSError when the file cannot be written (a full disk): the caller reports it."""
    path = session_dir / SESSION_FILE
    try:
        data = yaml.safe_load(path.read_text()) if path.is_file() else None
    except (OSError, yaml.YAMLError):
        data = None
    if not isinstance(data, dict):
        data = {"session": session_dir.name, "software_version": software_version(), "storage": storage, "episodes": []}
    data["episodes"] = [
        e
        for e in data.get("episodes") or []
        if not (replaces and isinstance(e, dict) and e.get("index") == entry["index"])
    ]
    data["episodes"].append(entry)
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False))
    tmp.replace(path)
