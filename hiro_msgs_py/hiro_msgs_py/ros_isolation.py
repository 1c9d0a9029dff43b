"""Keep a process's ROS traffic on this machine, on a ROS domain of its own (pure stdlib).

Every test session, benchmark and demo run calls ``isolate`` before it creates a ROS context:

* discovery stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, no static peers);
* ``ROS_DOMAIN_ID`` is the value of an explicit override variable when one is set (to pin
  a run to a domain), else a domain in 1..100 that no other process on this machine holds.

A domain is held by an exclusive ``flock`` on ``$TMPDIR/hiro_ros_domain_<id>.lock`` for the
life of the process (the kernel releases it when the process ends, also on a crash), so two
test sessions, a demo and a benchmark running side by side never see each other's nodes.
Domains above 101 are avoided: with the default port mapping their ports fall in Linux's
ephemeral range.  Children started afterwards inherit the environment, hence the domain: the
reserving process exports it as ``HIRO_RESERVED_DOMAIN_ID``, and a child that calls ``isolate``
again (a benchmark's worker re-running the benchmark module, say) keeps its parent's domain
instead of reserving another one.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import MutableMapping
from pathlib import Path
from typing import IO

DOMAIN_RANGE: tuple[int, int] = (1, 100)
"""Domains handed out by ``reserve_domain`` (inclusive)."""

MAX_DOMAIN_ID: int = 101
"""The largest ROS_DOMAIN_ID that is safe on Linux with the default port mapping."""

INHERITED_VAR: str = "HIRO_RESERVED_DOMAIN_ID"
"""Set by ``isolate`` to the domain it chose; children of that process keep it."""

_HELD: list[IO[bytes]] = []
"""Lock files held open for the life of the process (one per reservation)."""


class DomainError(RuntimeError):
    """No free domain, or an override that is not a valid domain id."""


def lock_path(domain: int, lock_dir: str | os.PathLike[str] | None = None) -> Path:
    """The lock file that reserves ``domain``."""
    return Path(lock_dir or tempfile.gettempdir()) / f"hiro_ros_domain_{domain}.lock"


def _hold(domain: int, lock_dir: str | os.PathLike[str] | None = None) -> bool:
    """Take ``domain``'s lock if it is free; True when taken (then held until exit)."""
    f = open(lock_path(domain, lock_dir), "wb")  # noqa: SIM115 (held open on purpose)
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return False
    _HELD.append(f)
    return True


def reserve_domain(lock_dir: str | os.PathLike[str] | None = None) -> int:
    """A domain in ``DOMAIN_RANGE`` that no other process on this machine holds, now held by
    this one until it exits.  The search starts at a pid-derived domain, so concurrent
    processes rarely contend for the same lock.  DomainError when every domain is held."""
    lo, hi = DOMAIN_RANGE
    count = hi - lo + 1
    start = os.getpid() % count
    for k in range(count):
        domain = lo + (start + k) % count
        if _hold(domain, lock_dir):
            return domain
    raise DomainError(
        f"every ROS domain {lo}..{hi} is held by another process on this machine "
        f"(lock files {lock_path(lo, lock_dir).parent}/hiro_ros_domain_*.lock)"
    )


def isolate(override_var: str, env: MutableMapping[str, str] | None = None) -> int:
    """Pin discovery to loopback and give this process its own domain; returns the domain.

    ``override_var`` names the variable that, when set, chooses the domain explicitly (e.g.
    ``HIRO_TEST_DOMAIN_ID``); a user's own ``ROS_DOMAIN_ID`` is deliberately not reused, so
    a run never joins the nodes of the user's other work.  A process whose parent isolated
    itself (``INHERITED_VAR`` set and equal to the inherited ``ROS_DOMAIN_ID``) keeps that
    domain: the parent holds its lock for as long as the child can need it."""
    env = os.environ if env is None else env
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    override = env.get(override_var, "").strip()
    inherited = env.get(INHERITED_VAR, "").strip()
    if override:
        domain = _parse_domain(override_var, override)
        # Held when free, so that processes reserving a domain pass this one by; an explicit
        # choice may be shared on purpose, so a held lock is not an error.
        _hold(domain)
    elif inherited and inherited == env.get("ROS_DOMAIN_ID", "").strip():
        domain = _parse_domain(INHERITED_VAR, inherited)
    else:
        domain = reserve_domain()
    env["ROS_DOMAIN_ID"] = str(domain)
    env[INHERITED_VAR] = str(domain)
    return domain


def _parse_domain(var: str, text: str) -> int:
    """``text`` (the value of ``var``) as a domain id in 0..MAX_DOMAIN_ID, else DomainError."""
    try:
        domain = int(text)
    except ValueError:
        raise DomainError(f"{var}={text!r} is not an integer domain id") from None
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise DomainError(f"{var}={domain} is outside 0..{MAX_DOMAIN_ID}")
    return domain
