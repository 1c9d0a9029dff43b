"""``hiro``: start HIRO executables the way ``ros2 run`` does, for users without ros2cli.

    hiro                          list every executable of the hiro_* packages
    hiro list
    hiro <exe> [args...]          run the unique executable of that name
    hiro <package> <exe> [args...]

The executable is resolved through the ament index exactly as ``ros2 run`` resolves it
(``<prefix of package>/lib/<package>/<exe>``) and then exec'd, so it runs the node's own
``main()``; ``--ros-args ...`` pass through untouched.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from hiro_msgs_py.launch import LaunchError, executable_path

PACKAGE_PREFIX = "hiro_"


def executables() -> dict[str, list[str]]:
    """Installed executables per hiro_* package, from the ament index."""
    from ament_index_python.packages import get_package_prefix, get_packages_with_prefixes

    found: dict[str, list[str]] = {}
    for package in sorted(get_packages_with_prefixes()):
        if not package.startswith(PACKAGE_PREFIX):
            continue
        lib = Path(get_package_prefix(package)) / "lib" / package
        if lib.is_dir():
            exes = sorted(p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK))
            if exes:
                found[package] = exes
    return found


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    table = executables()
    if not argv or argv[0] in ("list", "-h", "--help"):
        print("HIRO executables (run one with `hiro [<package>] <exe> [args]`):")
        for package, exes in table.items():
            for exe in exes:
                print(f"  {package} {exe}")
        return 0
    try:
        if argv[0] in table and len(argv) > 1:
            path, rest = executable_path(argv[0], argv[1]), argv[2:]
        else:
            owners = [pkg for pkg, exes in table.items() if argv[0] in exes]
            if not owners:
                raise LaunchError(f"no hiro executable {argv[0]!r}; `hiro list` shows them")
            if len(owners) > 1:
                raise LaunchError(f"{argv[0]!r} is in {owners}: say `hiro <package> {argv[0]}`")
            path, rest = executable_path(owners[0], argv[0]), argv[1:]
    except LaunchError as err:
        print(f"hiro: {err}", file=sys.stderr)
        return 2
    os.execv(str(path), [str(path), *rest])
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
