"""Start installed executables as separate processes and stop them reliably.

launch / launch_ros are not available from PyPI, so the demo, the tests and the ``hiro``
command share this small replacement.  Executables are resolved through the ament index
exactly as ``ros2 run`` resolves them (``<prefix of package>/lib/<package>/<exe>``).  Each
process gets its own process group, so stopping it also stops its children (the ROS wheels
re-execute the interpreter once).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


class LaunchError(RuntimeError):
    """An executable is missing, exited early, or did not become ready in time."""


def executable_path(package: str, exe: str) -> Path:
    """Resolve ``ros2 run <package> <exe>``: ``<prefix>/lib/<package>/<exe>``, or LaunchError."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise LaunchError(f"package {package!r} not found (is the workspace built and `source env.sh` done?)") from None
    path = prefix / "lib" / package / exe
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise LaunchError(f"no executable {exe!r} in package {package!r} ({path})")
    return path


def ros_args(**params: object) -> list[str]:
    """``--ros-args -p name:=value ...`` for ``params`` in their order, values as a ROS
    parameter's YAML: ``True`` -> ``true``, a list or tuple -> ``[a,b]``, others ``str()``."""

    def text(value: object) -> str:
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, (list, tuple)):
            return "[" + ",".join(text(v) for v in value) + "]"
        return str(value)

    out = ["--ros-args"]
    for name, value in params.items():
        out += ["-p", f"{name}:={text(value)}"]
    return out


@dataclass
class Process:
    """A started executable whose combined stdout/stderr goes to ``log_path``."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def tail(self, chars: int = 4000) -> str:
        return self.output()[-chars:]

    def running(self) -> bool:
        return self.popen.poll() is None

    def wait_until(self, ready: str | Callable[[], bool], timeout: float) -> None:
        """Wait for a regex in the output or a predicate; LaunchError with the output if not."""
        regex = re.compile(ready) if isinstance(ready, str) else None
        deadline = time.monotonic() + timeout
        while True:
            if regex is not None and regex.search(self.output()):
                return
            if regex is None and ready():  # type: ignore[operator]
                return
            if not self.running():
                raise LaunchError(
                    f"{self.name} exited with code {self.popen.returncode} before "
                    f"it was ready; its output:\n{self.tail()}"
                )
            if time.monotonic() > deadline:
                what = f"print {ready!r}" if regex is not None else "become ready"
                raise LaunchError(f"{self.name} did not {what} within {timeout:.0f} s; its output:\n{self.tail()}")
            time.sleep(0.05)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int | None:
        """``stop_process`` of this process (and its group); returns the exit code."""
        return stop_process(self.popen, sig, timeout)


def stop_process(popen: subprocess.Popen[Any], sig: int = signal.SIGINT, timeout: float = 10.0) -> int | None:
    """Stop a process started with ``start_new_session=True`` and everything in its group.

    Sends ``sig`` (SIGINT: a node's Ctrl-C, so it cleans up) to the process group, waits
    ``timeout`` s, then escalates to SIGTERM and SIGKILL (5 s each); finally SIGKILLs what is
    left in the group (the ROS wheels re-execute the interpreter once).  Returns the exit code
    (negative: the signal that ended it)."""
    if popen.poll() is None:
        for s, wait in ((sig, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            try:
                os.killpg(popen.pid, s)
            except ProcessLookupError:
                break
            try:
                popen.wait(wait)
                break
            except subprocess.TimeoutExpired:
                continue
    try:  # children left in the group
        os.killpg(popen.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    return popen.poll()


def start(
    package: str,
    exe: str,
    args: Sequence[str] = (),
    *,
    log_path: Path,
    env: Mapping[str, str] | None = None,
    ready: str | Callable[[], bool] | None = None,
    timeout: float = 30.0,
) -> Process:
    """Start ``<package> <exe> args...`` in its own process group, optionally waiting until ready.

    On a readiness failure the process is stopped before LaunchError is raised.
    """
    path = executable_path(package, exe)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    full_env = {**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_LOGGING_BUFFERED_STREAM": "0", **(env or {})}
    with open(log_path, "wb") as log:
        popen = subprocess.Popen(
            [str(path), *args],
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=full_env,
            start_new_session=True,
        )
    proc = Process(f"{package}/{exe}", popen, log_path)
    if ready is not None:
        try:
            proc.wait_until(ready, timeout)
        except LaunchError:
            proc.stop()
            raise
    return proc
