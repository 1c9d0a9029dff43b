"""Root pytest configuration: ROS isolation for every test, and the process harness.

Importing this file (pytest does so before any test module) pins discovery to this machine
and gives the test session its own ROS_DOMAIN_ID (reserved by a lock file, so two sessions on
one machine never share one) and no DDS traffic leaves loopback.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from typing import IO

_DOMAIN_LOCK: IO[bytes] | None = None
"""Held open for the whole session: the lock that reserves this session's domain."""


def _reserve_domain() -> int:
    """A ROS domain in 1..100 (valid on Linux with the default port mapping) that no other
    test session on this machine holds: each session takes an exclusive lock on
    ``$TMPDIR/hiro_ros_domain_<id>.lock``, starting from a pid-derived id.  (A bare
    ``pid % 100`` let two sessions collide and see each other's nodes.)"""
    global _DOMAIN_LOCK
    start = os.getpid() % 100
    for k in range(100):
        domain = 1 + (start + k) % 100
        f = open(os.path.join(tempfile.gettempdir(), f"hiro_ros_domain_{domain}.lock"), "wb")  # noqa: SIM115
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _DOMAIN_LOCK = f
        return domain
    raise RuntimeError("every ROS domain 1..100 is held by another test session on this machine")


os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
if "HIRO_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["HIRO_TEST_DOMAIN_ID"]
else:
    os.environ["ROS_DOMAIN_ID"] = str(_reserve_domain())

pytest_plugins = ["tests.harness"]
