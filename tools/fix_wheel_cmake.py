"""Rewrite the build-machine paths that the ROS 2 Jazzy PyPI wheels bake into their CMake exports.

The wheels' exported targets name ``/opt/python/cp311-cp311/include/python3.11`` and that
machine's numpy include directory; CMake then stops with "includes non-existent path".  This
rewrites both to this interpreter's directories.  Idempotent; a no-op on an apt install of ROS.

Usage: python tools/fix_wheel_cmake.py [PREFIX]   (PREFIX defaults to sys.prefix, the venv)
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_MACHINE = "/opt/python/cp311-cp311"
REPLACEMENTS = {
    f"{BUILD_MACHINE}/lib/python3.11/site-packages/numpy/_core/include": numpy.get_include(),
    f"{BUILD_MACHINE}/include/python3.11": sysconfig.get_paths()["include"],
}


def fix(prefix: Path) -> int:
    """Rewrite every affected ``share/**/*.cmake`` under ``prefix``; return the files changed."""
    changed = 0
    for path in (prefix / "share").rglob("*.cmake"):
        text = path.read_text()
        if BUILD_MACHINE not in text:
            continue
        for old, new in REPLACEMENTS.items():
            text = text.replace(old, new)
        path.write_text(text)
        changed += 1
    return changed


if __name__ == "__main__":
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(sys.prefix)
    print(f"fix_wheel_cmake: rewrote {fix(root)} CMake files under {root}")
