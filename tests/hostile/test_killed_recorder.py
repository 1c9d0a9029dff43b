"""The recorder SIGKILLed in the middle of a ``wearer`` episode (installed ``sim``, ``wearer``,
``recorder`` as separate processes): the wearer reports the failed stop and exits non-zero
instead of hanging; ``recover`` salvages the killed bag (readable, flagged recovered, what was
flushed before the kill kept); a restarted recorder continues the session and the next
wearer episode records cleanly as the next index, the salvaged one untouched."""

from __future__ import annotations

import re
import signal
import subprocess
from pathlib import Path
from typing import Any

import pytest

from hiro_msgs_py import topics as T
from hiro_teach import bag_io

from .rigs import DiagWatch

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def recorder(start_exe: Any, out: Path) -> Any:
    return start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={out}", "-p", "session_name:=w"]
        + ["-p", "flush_period_s:=0.2", "-p", "diagnostics_rate_hz:=5.0"],
        ready="recorder ready",
    )


def wearer(start_exe: Any, seed: int) -> Any:
    return start_exe(
        "hiro_sim",
        "wearer",
        ["--ros-args", "-p", "tasks:=[cup]", "-p", "episodes_per_task:=1", "-p", f"seed:={seed}"]
        + ["-p", "service_timeout_s:=10.0"],
    )


def test_recorder_killed_during_wearer_episode(start_exe: Any, ros_node: Any, tmp_path: Path) -> None:
    from ament_index_python.packages import get_package_prefix

    start_exe(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=realtime", "-p", "task:=cup", "-p", "camera_rate_hz:=0.0"],
        ready=r"sim ready",
        timeout=60.0,
    )
    rec = recorder(start_exe, tmp_path)
    diag = DiagWatch(ros_node, "recorder: recording").attach()
    first = wearer(start_exe, seed=4)
    first.wait_for_output(r"recording \S+", timeout=120.0)
    key = f"written /{T.JOINT_STATES}"
    diag.wait(lambda d: int(d.get(key, 0)) > 300, timeout=60.0, what="300 joint states written")
    written_before_kill = diag.count(key)
    rec.stop(signal.SIGKILL)

    # the wearer's stop_episode cannot be answered: it says so and exits 1, no hang
    assert first.popen.wait(90) == 1, first.tail()
    assert "recorder/stop_episode" in first.output() or "services not available" in first.output(), first.tail()

    session = tmp_path / "w"
    killed = session / "episode_0000"
    with pytest.raises(bag_io.NeedsRecoveryError):
        bag_io.open_episode(killed)
    exe = Path(get_package_prefix("hiro_teach")) / "lib" / "hiro_teach" / "recover"
    out = subprocess.run([str(exe), str(session)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "recovered" in out.stdout, out.stdout + out.stderr
    with bag_io.open_episode(killed) as ep:
        assert ep.recovered and ep.metadata.success == "unknown" and ep.metadata.task == "cup"
        salvaged = ep.topics["/" + T.JOINT_STATES].count
    # what was flushed before the kill is back (the last flush period may be lost)
    assert salvaged >= written_before_kill - 200, (salvaged, written_before_kill)  # 1 s at 200 Hz

    # the next episode starts cleanly: a new recorder continues the session
    recorder(start_exe, tmp_path)
    second = wearer(start_exe, seed=5)
    second.wait_for_output(r"\[wearer\] done: cup [01]/1", timeout=240.0)
    assert second.popen.wait(30) == 0, second.tail()
    saved = re.search(r"saved (\S+) \((\d+) messages, (\d+) dropped\)", second.output())
    assert saved and Path(saved.group(1)) == session / "episode_0001", second.output()[-2000:]
    assert int(saved.group(3)) == 0
    with bag_io.open_episode(session / "episode_0001") as ep:
        assert not ep.recovered and ep.metadata.success in ("true", "false")
        assert ep.topics["/" + T.JOINT_STATES].count > 100
    with bag_io.open_episode(killed) as ep:  # the salvaged one untouched
        assert ep.topics["/" + T.JOINT_STATES].count == salvaged
    print(f"\nrecorder killed after {written_before_kill} joint states written; recover salvaged {salvaged}")
