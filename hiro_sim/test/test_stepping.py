"""The hand-off between the sim node's callbacks and its stepping thread (hiro_sim.stepping),
and the compiled batch's stop on that hand-off's flag."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation
from hiro_sim.stepping import Inbox, InboxClosed, PublishQueue


def _stepper(inbox: Inbox, stop: threading.Event) -> threading.Thread:
    """A stand-in stepping thread: runs the jobs until ``stop``."""

    def run() -> None:
        while not stop.is_set() and not inbox.closed:
            inbox.run_pending()
            inbox.wait(0.01)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_posted_jobs_run_in_order_on_the_stepping_side_and_raise_the_flag() -> None:
    inbox = Inbox()
    ran: list[int] = []
    assert inbox.flag[0] == 0
    for i in range(3):
        assert inbox.post(lambda i=i: ran.append(i))
    assert inbox.flag[0] == 1 and ran == []  # nothing runs until the stepping side asks
    assert inbox.run_pending() == 3
    assert ran == [0, 1, 2] and inbox.flag[0] == 0
    assert inbox.run_pending() == 0


def test_call_returns_the_result_or_raises_the_error_from_the_other_thread() -> None:
    inbox, stop = Inbox(), threading.Event()
    thread = _stepper(inbox, stop)
    try:
        names: list[str] = []
        assert inbox.call(lambda: (names.append(threading.current_thread().name), 42)[1]) == 42
        assert names and names[0] != threading.current_thread().name
        with pytest.raises(ZeroDivisionError):
            inbox.call(lambda: 1 / 0)
        assert inbox.call(lambda: "still serving") == "still serving"
    finally:
        stop.set()
        thread.join(5)


def test_a_closed_inbox_drops_posts_and_fails_calls_with_the_cause() -> None:
    inbox = Inbox()
    cause = RuntimeError("physics blew up")
    inbox.close(cause)
    assert inbox.closed and inbox.flag[0] == 1  # a running batch would return
    assert inbox.post(lambda: None) is False
    with pytest.raises(InboxClosed) as info:
        inbox.call(lambda: 1)
    assert info.value.__cause__ is cause


def test_a_call_waiting_when_the_thread_stops_fails_instead_of_hanging() -> None:
    inbox = Inbox()  # no stepping thread: the job is never run
    closer = threading.Timer(0.2, inbox.close)
    closer.start()
    t0 = time.monotonic()
    with pytest.raises(InboxClosed):
        inbox.call(lambda: 1)
    assert time.monotonic() - t0 < 2.0
    closer.join()


def test_close_and_post_wake_a_waiting_stepping_thread() -> None:
    inbox = Inbox()
    woke = threading.Event()

    def waiter() -> None:
        inbox.wait(30.0)
        woke.set()

    threading.Thread(target=waiter, daemon=True).start()
    time.sleep(0.05)
    inbox.post(lambda: None)
    assert woke.wait(5.0)
    inbox.run_pending()
    woke.clear()
    threading.Thread(target=waiter, daemon=True).start()
    time.sleep(0.05)
    inbox.close()
    assert woke.wait(5.0)


def test_the_flag_must_be_one_int64() -> None:
    with pytest.raises(ValueError, match="int64"):
        Inbox(np.zeros(1))


def test_a_raised_flag_ends_a_compiled_batch_after_one_tick() -> None:
    sim = Simulation("cup", 3)
    runner = HandSimRunner(sim)  # DISARMED: no watchdog deadline ends the batch
    inbox = Inbox(runner.interrupt)
    assert runner.run_ticks(40) == 40  # no job waiting: the whole batch
    inbox.post(lambda: None)
    t0 = sim.time
    assert runner.run_ticks(40) == 1
    assert sim.time == pytest.approx(t0 + runner.control_period)
    inbox.run_pending()
    assert runner.run_ticks(40) == 40


def wait_asleep(out: PublishQueue, timeout: float = 5.0) -> None:
    """Wait until the queue's worker has found no job and gone to sleep (fail after ``timeout``)."""
    deadline = time.monotonic() + timeout
    while not out._sleeping:
        assert time.monotonic() < deadline, f"the publish worker did not go to sleep in {timeout} s"
        time.sleep(0.001)


def test_publish_queue_runs_jobs_in_order_on_its_thread_and_reports_errors() -> None:
    errors: list[BaseException] = []
    out = PublishQueue(errors.append)
    seen: list[tuple[int, str]] = []
    try:
        for i in range(500):
            out.put(lambda i=i: seen.append((i, threading.current_thread().name)))
            if i == 250:
                out.put(lambda: 1 / 0)  # a failing publish is reported, the rest goes out
            if i % 50 == 0:
                out.wake()
        out.wake()
        assert out.flush(10.0)
        assert [i for i, _ in seen] == list(range(500))
        assert {name for _, name in seen} == {"hiro_sim-publish"}
        assert len(errors) == 1 and isinstance(errors[0], ZeroDivisionError)
        wait_asleep(out)  # a put + wake must still be seen at once
        t0 = time.monotonic()
        done = threading.Event()
        out.put(done.set)
        out.wake()
        assert done.wait(5.0) and time.monotonic() - t0 < 0.5  # not the 1 s safety net
    finally:
        out.close()


def test_publish_queue_close_sends_what_is_queued() -> None:
    out = PublishQueue(lambda err: None)
    seen: list[int] = []
    for i in range(100):
        out.put(lambda i=i: (time.sleep(0.001), seen.append(i)))
    out.close()  # no wake: close itself flushes
    assert seen == list(range(100))


def test_a_polling_publish_queue_finds_jobs_without_being_woken() -> None:
    """``poll_s`` (the ``sim`` node's fast mode): ``wake`` does nothing, the worker looks for
    jobs every ``poll_s``; jobs still run in order, within a few polls."""
    out = PublishQueue(lambda err: None, poll_s=0.002)
    seen: list[int] = []
    try:
        wait_asleep(out)  # the worker is asleep in its poll
        for i in range(200):
            out.put(lambda i=i: seen.append(i))
        done = threading.Event()
        t0 = time.monotonic()
        out.put(done.set)
        out.wake()  # a no-op here
        assert done.wait(5.0) and time.monotonic() - t0 < 0.5
        assert seen == list(range(200))
    finally:
        out.close()
