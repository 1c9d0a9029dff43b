"""The root conftest reserves a ROS domain per test session with a lock file, so two sessions
on one machine never share a domain.  Exercised in child processes with a private TMPDIR (the
lock folder), so real sessions running beside this one are not disturbed."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = "import conftest, os; print(os.environ['ROS_DOMAIN_ID'])"


def _probe(lock_dir: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "TMPDIR": str(lock_dir)}
    env.pop("HIRO_TEST_DOMAIN_ID", None)
    return subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, env=env, text=True,
                          capture_output=True, timeout=60)


def test_a_session_takes_the_one_free_domain_and_fails_clearly_when_none_is(tmp_path: Path) -> None:
    held = []
    try:
        for domain in range(1, 101):
            if domain == 37:
                continue
            f = open(tmp_path / f"hiro_ros_domain_{domain}.lock", "wb")  # noqa: SIM115
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(f)
        first = _probe(tmp_path)
        assert first.returncode == 0, first.stderr
        assert first.stdout.strip() == "37"
        f = open(tmp_path / "hiro_ros_domain_37.lock", "wb")  # noqa: SIM115
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        held.append(f)
        none_left = _probe(tmp_path)
        assert none_left.returncode != 0
        assert "every ROS domain 1..100 is held by another test session" in none_left.stderr
    finally:
        for f in held:
            f.close()
    # released: the next session gets a domain again
    again = _probe(tmp_path)
    assert again.returncode == 0 and 1 <= int(again.stdout) <= 100, again.stderr
