"""The session folder's ``session.yaml``: one entry per stopped or discarded episode (pure).

The recorder adds an entry when an episode ends.  ``episodes`` is the file's last key, a block
list, so an entry is *appended* as one more ``- ...`` item in one ``write`` call (a killed
recorder leaves whole items): ending an episode costs the same in a session of any length, and
the index is never parsed while recording (docs/design.md, "Soak").  The file is written whole,
through a temporary file and a rename (a crash leaves the old or the new version), when it is
new, unreadable, or when an entry replaces an earlier one of the same index (a discarded
episode's index is reused).  A missing or unreadable file starts a new one (the bags, not this
index, are the record).
"""

from __future__ import annotations

import errno
import functools
import os
from pathlib import Path
from typing import Any

import yaml

from hiro_teach import __version__

SESSION_FILE = "session.yaml"
"""The index's file name inside a session folder."""


@functools.cache
def software_version() -> str:
    """``hiro_teach <version>, rosbags <version>`` for the bags' ``hiro.software_version``
    (looked up once per process: ``importlib.metadata`` scans the search path each time)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        rosbags = version("rosbags")
    except PackageNotFoundError:
        rosbags = "?"
    return f"hiro_teach {__version__}, rosbags {rosbags}"


def record_episode(session_dir: Path, storage: str, entry: dict[str, Any], *, replaces: bool = False) -> None:
    """Add ``entry`` (a mapping with at least ``index``) to ``session_dir``'s index: appended, or
    with ``replaces`` an earlier entry of the same index goes and the file is rewritten.
    OSError when the file cannot be written (a full disk): the caller reports it."""
    path = session_dir / SESSION_FILE
    if not replaces and _appendable(path):
        item = yaml.safe_dump([entry], sort_keys=False).encode()
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
        try:
            size = os.fstat(fd).st_size
            if os.write(fd, item) < len(item):  # the disk filled under it: no torn item is left
                os.ftruncate(fd, size)
                raise OSError(errno.ENOSPC, "no space left for the session index entry", str(path))
        finally:
            os.close(fd)
        return
    try:
        data = yaml.safe_load(path.read_text()) if path.is_file() else None
    except (OSError, yaml.YAMLError):
        data = None
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        data = {"session": session_dir.name, "software_version": software_version(), "storage": storage, "episodes": []}
    episodes = data.pop("episodes")  # re-inserted last: later entries are appended to it
    if replaces:
        episodes = [e for e in episodes if not (isinstance(e, dict) and e.get("index") == entry["index"])]
    data["episodes"] = [*episodes, entry]
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False))
    tmp.replace(path)


_TAIL_BYTES = 4096
"""How much of the file's end ``_appendable`` reads (an entry is a few hundred bytes)."""


def _appendable(path: Path) -> bool:
    """The file ends with a whole item of a block list at column 0, the ``episodes`` list this
    module writes last (its last line that starts at column 0 begins with ``- ``, and the file
    ends with a newline): an append is one more item of the same list.  Read from the end
    only; False (rewrite whole) when in doubt."""
    try:
        with path.open("rb") as f:
            size = f.seek(0, 2)
            f.seek(max(0, size - _TAIL_BYTES))
            tail = f.read()
    except OSError:
        return False
    if not tail.endswith(b"\n"):
        return False
    top = [ln for ln in tail.split(b"\n")[1:-1] if ln and not ln.startswith((b" ", b"\t"))]
    return bool(top) and top[-1].startswith(b"- ")
