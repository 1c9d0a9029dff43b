"""Hand-off from the ``sim`` node's ROS callbacks to its stepping thread (pure: no ROS).

The stepping thread owns the simulation: it is the only thread that touches the physics, the
controller and the published messages.  ROS callbacks run on the executor's thread and do not
touch them; they *post* jobs to an ``Inbox`` (commands: fire and forget) or *call* through it
(services: wait for the answer), and the stepping thread runs the jobs between compiled
batches.  Posting sets ``flag[0]``, which a running batch reads after every control tick
(``HandSimRunner.interrupt``), so a command waits for at most one control tick of compute, not
for a whole batch; and the executor never has to be visited between batches, so it costs
nothing while no message arrives (it sleeps in ``rcl_wait``).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

CALL_POLL_S = 0.1
"""How often a waiting ``call`` checks whether the inbox was closed meanwhile."""


class InboxClosed(RuntimeError):
    """The stepping thread has stopped (shut down, or failed: the error is the cause)."""


class Inbox:
    """Jobs for the stepping thread, oldest first.

    ``flag``: the ``(1,)`` int64 array the stepping thread's batches watch (non-zero = jobs are
    waiting); by default a new one.
    """

    def __init__(self, flag: np.ndarray | None = None) -> None:
        self.flag = flag if flag is not None else np.zeros(1, dtype=np.int64)
        if self.flag.shape != (1,) or self.flag.dtype != np.int64:
            raise ValueError(f"flag must be a (1,) int64 array, got {self.flag.shape} {self.flag.dtype}")
        self._cv = threading.Condition()
        self._jobs: deque[Callable[[], object]] = deque()
        self._closed: BaseException | None = None

    # ------------------------------------------------------------ posting side (callbacks)
    def post(self, job: Callable[[], object]) -> bool:
        """Queue ``job`` for the stepping thread; False (dropped) once the inbox is closed."""
        with self._cv:
            if self._closed is not None:
                return False
            self._jobs.append(job)
            self.flag[0] = 1
            self._cv.notify_all()
        return True

    def call(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` on the stepping thread and return its result (or raise its exception).
        Raises ``InboxClosed`` when the stepping thread stops before running it."""
        done = threading.Event()
        box: dict[str, Any] = {}

        def job() -> None:
            try:
                box["value"] = fn()
            except BaseException as err:  # handed to the caller, re-raised there
                box["error"] = err
            finally:
                done.set()

        if not self.post(job):
            raise InboxClosed("the simulation's stepping thread has stopped") from self._closed
        while not done.wait(CALL_POLL_S):
            # Closed: a job already running finishes (the thread stops after it); one still
            # queued never runs.
            if self._closed is not None and not done.wait(CALL_POLL_S):
                raise InboxClosed("the simulation's stepping thread stopped before answering") from self._closed
        if "error" in box:
            raise box["error"]
        return box["value"]  # type: ignore[no-any-return]

    # ------------------------------------------------------------ stepping thread's side
    def run_pending(self) -> int:
        """Run every job posted so far, oldest first; returns how many ran."""
        with self._cv:
            if not self._jobs:
                return 0
            jobs = list(self._jobs)
            self._jobs.clear()
            self.flag[0] = 0
        for job in jobs:
            job()
        return len(jobs)

    def wait(self, timeout: float | None) -> None:
        """Sleep until a job is posted, the inbox is closed, or ``timeout`` s have passed."""
        with self._cv:
            if not self._jobs and self._closed is None:
                self._cv.wait(timeout)

    @property
    def closed(self) -> bool:
        return self._closed is not None

    def close(self, cause: BaseException | None = None) -> None:
        """No more jobs: later posts are dropped, waiting and later calls raise
        ``InboxClosed`` (from ``cause``), and ``flag`` is set so a running batch returns."""
        with self._cv:
            if self._closed is None:
                self._closed = cause if cause is not None else InboxClosed("closed")
            self.flag[0] = 1
            self._cv.notify_all()


class PublishQueue:
    """Publishing on a worker thread, in the order the stepping thread asked for it.

    On this machine a ``publish`` right after a compiled batch costs 60-150 us (the DDS path
    runs on caches the physics has just evicted; 8-15 us in a tight loop), which at 10x real
    time is 10-25 % of the stepping thread.  So the stepping thread only captures what a
    message must say (a stamp and copies of the numbers) and queues a job; the worker, on the
    other core, fills the messages it owns and publishes them.  ``put`` never blocks and does
    no system call; ``wake`` (once per group of jobs) wakes the worker if it sleeps.  With
    ``poll_s`` the worker is never woken: it looks for jobs every ``poll_s`` seconds, so the
    stepping thread makes no wake-up call at all (see ``hiro_sim.sim_streams.FAST_PUBLISH_POLL_S``).
    """

    def __init__(
        self, on_error: Callable[[BaseException], None], name: str = "hiro_sim-publish", poll_s: float | None = None
    ) -> None:
        self._on_error = on_error
        self._poll_s = poll_s
        self._cv = threading.Condition()
        self._jobs: deque[Callable[[], None]] = deque()
        self._sleeping = False
        self._busy = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, job: Callable[[], None]) -> None:
        """Queue ``job`` (runs on the worker after every job queued before it)."""
        self._jobs.append(job)  # deque.append is atomic; the worker pops from the left

    def wake(self) -> None:
        """Make sure the worker sees the queued jobs (call after a group of ``put``; with
        ``poll_s``, nothing: the worker finds them within ``poll_s``)."""
        if self._sleeping and self._poll_s is None:
            with self._cv:
                self._cv.notify()

    def flush(self, timeout: float = 5.0) -> bool:
        """Wait until every job queued so far has run; False on timeout."""
        deadline = time.monotonic() + timeout
        with self._cv:
            self._cv.notify()
            while self._jobs or self._busy:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self._thread.is_alive():
                    return False
                self._cv.wait(min(remaining, 0.01))
        return True

    def close(self, timeout: float = 5.0) -> None:
        """Run what is queued, then stop the worker."""
        self.flush(timeout)
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        self._thread.join(timeout)

    def _run(self) -> None:
        jobs, cv = self._jobs, self._cv
        while True:
            with cv:
                while not jobs and not self._closed:
                    self._sleeping = True
                    if jobs:  # queued between the test and the flag: do not sleep on it
                        break
                    cv.wait(self._poll_s or 1.0)  # (else a safety net only: wake() notifies)
                self._sleeping = False
                if not jobs and self._closed:
                    return
                self._busy = True
            try:
                while jobs:
                    job = jobs.popleft()
                    try:
                        job()
                    except Exception as err:  # reported, publishing goes on
                        self._on_error(err)
            finally:
                with cv:
                    self._busy = False
                    cv.notify_all()
