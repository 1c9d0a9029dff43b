"""require_positive (the one "finite and > 0" check) and launch.stop_process on real processes."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time

import pytest

from hiro_msgs_py.launch import stop_process
from hiro_msgs_py.validation import require_exact_keys, require_positive, require_positive_fields


class MyError(ValueError):
    pass


@pytest.mark.parametrize("bad", [0, 0.0, -1.5, math.nan, math.inf, -math.inf, True, "3", None])
def test_require_positive_refuses(bad: object) -> None:
    with pytest.raises(MyError, match=rf"rate_hz must be finite and > 0, got {bad!r}"):
        require_positive("rate_hz", bad, MyError)


def test_require_positive_accepts_and_checks_fields() -> None:
    assert require_positive("x", 3) == 3.0
    assert require_positive("x", 1e-9) == 1e-9

    class Cfg:
        a, b = 1.0, -2.0

    require_positive_fields(Cfg(), ("a",))
    with pytest.raises(ValueError, match="b must be finite and > 0, got -2.0"):
        require_positive_fields(Cfg(), ("a", "b"))


def test_require_exact_keys_names_the_unknown_and_the_missing() -> None:
    require_exact_keys("f.yaml", "joints", ["b", "a"], ["a", "b"], MyError)
    with pytest.raises(MyError, match=r"^f.yaml: unknown joints \['x', 'y'\], missing joints \['c'\]$"):
        require_exact_keys("f.yaml", "joints", {"y": 1, "a": 2, "x": 3, "b": 4}, ["a", "b", "c"], MyError)
    with pytest.raises(MyError, match=r"unknown joints \[\], missing joints \['a', 'b'\]"):
        require_exact_keys("f.yaml", "joints", [], ("a", "b"), MyError)


STUBBORN = """
import signal, subprocess, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
child = subprocess.Popen([sys.executable, "-c", "import signal, time; "
                          "signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(600)"])
print(child.pid, flush=True)
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_stop_process_escalates_to_sigkill_and_stops_the_group() -> None:
    popen = subprocess.Popen(
        [sys.executable, "-c", STUBBORN], stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    assert popen.stdout is not None
    child = int(popen.stdout.readline())
    start = time.monotonic()
    code = stop_process(popen, signal.SIGINT, timeout=0.5)
    assert code == -signal.SIGKILL  # SIGINT and SIGTERM ignored: SIGKILL ended it
    assert time.monotonic() - start < 15.0
    deadline = time.monotonic() + 5.0
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child), "the grandchild in the process group survived"


def test_stop_process_returns_the_code_of_a_clean_exit() -> None:
    # the child's own SIGINT handler: a shell that starts a job in the background (no job
    # control) leaves SIGINT ignored, and an ignored SIGINT is inherited
    script = (
        "import signal, time\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "try:\n print('ready', flush=True)\n time.sleep(60)\nexcept KeyboardInterrupt:\n exit(3)"
    )
    popen = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, start_new_session=True)
    assert popen.stdout is not None and popen.stdout.readline() == "ready\n"  # its handler is in place
    assert stop_process(popen) == 3


def test_ros_args_formats_parameters_as_ros_yaml() -> None:
    from hiro_msgs_py.launch import ros_args

    args = ros_args(tasks=["cup", "faucet"], seed=1, record=True, dry=False, timeout_s=30.0, name="a b")
    assert args == [
        "--ros-args",
        "-p",
        "tasks:=[cup,faucet]",
        "-p",
        "seed:=1",
        "-p",
        "record:=true",
        "-p",
        "dry:=false",
        "-p",
        "timeout_s:=30.0",
        "-p",
        "name:=a b",
    ]
    assert ros_args() == ["--ros-args"]
