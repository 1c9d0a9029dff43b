"""The root conftest reserves a ROS domain per test session with a lock file
(hiro_msgs_py.ros_isolation), so two sessions on one machine never share a domain.  Exercised
in child processes with a private TMPDIR (the lock folder), so real sessions running beside
this one are not disturbed."""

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
    env.pop("HIRO_RESERVED_DOMAIN_ID", None)  # a session of its own, not a child of this one
    return subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, env=env, text=True, capture_output=True, timeout=60)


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
        assert "every ROS domain 1..100 is held by another process" in none_left.stderr
    finally:
        for f in held:
            f.close()
    # released: the next session gets a domain again
    again = _probe(tmp_path)
    assert again.returncode == 0 and 1 <= int(again.stdout) <= 100, again.stderr


def _isolate(env: dict[str, str]) -> int:
    from hiro_msgs_py.ros_isolation import isolate

    return isolate("HIRO_X_DOMAIN_ID", env)


def test_an_explicit_override_wins_and_discovery_is_pinned_to_loopback() -> None:
    env = {
        "HIRO_X_DOMAIN_ID": "42",
        "ROS_DOMAIN_ID": "0",
        "ROS_STATIC_PEERS": "10.0.0.9",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
    }
    assert _isolate(env) == 42
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_STATIC_PEERS" not in env


def test_a_bad_override_is_a_clear_error() -> None:
    import pytest

    from hiro_msgs_py.ros_isolation import DomainError

    for bad, text in (("abc", "not an integer"), ("150", "outside 0..101"), ("-1", "outside")):
        with pytest.raises(DomainError, match=text):
            _isolate({"HIRO_X_DOMAIN_ID": bad})


def test_a_users_own_domain_is_not_reused(tmp_path: Path) -> None:
    """Without the override the process reserves a domain of its own even when the shell
    has ROS_DOMAIN_ID set (it must not join the user's other nodes)."""
    code = (
        "import os; from hiro_msgs_py.ros_isolation import isolate; "
        "print(isolate('HIRO_X_DOMAIN_ID'), os.environ['ROS_DOMAIN_ID'])"
    )
    env = {**os.environ, "TMPDIR": str(tmp_path), "ROS_DOMAIN_ID": "0"}
    env.pop("HIRO_X_DOMAIN_ID", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, text=True, capture_output=True, timeout=60)
    assert out.returncode == 0, out.stderr
    got, exported = out.stdout.split()
    assert got == exported and 1 <= int(got) <= 100
    assert (tmp_path / f"hiro_ros_domain_{got}.lock").exists()


def test_an_explicit_domain_is_passed_by_when_others_reserve(tmp_path: Path) -> None:
    """A process on an explicit domain (e.g. HIRO_TEST_DOMAIN_ID=42) holds its lock, so a session that reserves
    one starting from that domain takes another."""
    code = (
        "import os, sys, time; from hiro_msgs_py.ros_isolation import isolate; "
        "isolate('HIRO_X_DOMAIN_ID'); print('held', flush=True); time.sleep(30)"
    )
    env = {**os.environ, "TMPDIR": str(tmp_path), "HIRO_X_DOMAIN_ID": "42"}
    holder = subprocess.Popen([sys.executable, "-c", code], env=env, text=True, stdout=subprocess.PIPE)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        f = open(tmp_path / "hiro_ros_domain_42.lock", "wb")  # noqa: SIM115
        try:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                taken = False
            except OSError:
                taken = True
        finally:
            f.close()
        assert taken, "the explicit domain's lock was not held"
    finally:
        holder.kill()
        holder.wait(10)


def test_a_child_keeps_its_parents_reserved_domain(tmp_path: Path) -> None:
    """A process started by an isolated one (a benchmark's worker re-running the benchmark
    module) calls ``isolate`` again and stays on its parent's domain, not on one of its own."""
    child = "from hiro_msgs_py.ros_isolation import isolate; print(isolate('HIRO_Y_DOMAIN_ID'))"
    parent = (
        "import os, subprocess, sys; from hiro_msgs_py.ros_isolation import isolate; "
        "mine = isolate('HIRO_X_DOMAIN_ID'); "
        f"out = subprocess.run([sys.executable, '-c', {child!r}], text=True, capture_output=True, "
        "timeout=60, check=True).stdout.split(); "
        "print(mine, out[0])"
    )
    env = {**os.environ, "TMPDIR": str(tmp_path), "ROS_DOMAIN_ID": "0"}
    for var in ("HIRO_X_DOMAIN_ID", "HIRO_Y_DOMAIN_ID"):
        env.pop(var, None)
    out = subprocess.run([sys.executable, "-c", parent], env=env, text=True, capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr
    mine, childs = out.stdout.split()
    assert 1 <= int(mine) <= 100
    assert childs == mine
    # the child reserved nothing of its own
    assert sorted(p.name for p in tmp_path.glob("hiro_ros_domain_*.lock")) == [f"hiro_ros_domain_{mine}.lock"]
