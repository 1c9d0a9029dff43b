"""``ros2 run hiro_teach teach``: record episodes from the terminal, like LeRobot's recorder.

Keys (the recorder node must be running)::

    n / space / enter / ->   stop this episode (labelled success unless marked failed), start next
    f                        toggle the current episode's label: success <-> failure
    r / <-                   discard this episode and record it again
    q / Esc / Ctrl-C         stop this episode (labelled) and quit

Options: ``--task``, ``--operator``, ``--notes``, ``--num-episodes`` (quit after that many),
``--episode-time-s`` (go to the next episode automatically after that long, 0 = never).
"""

from __future__ import annotations

import argparse
import os
import select
import sys
import termios
import time
import tty
from collections.abc import Sequence
from typing import Any

KEY_NEXT = {"n", " ", "\r", "\n", "\x1b[C"}
KEY_FAIL = {"f"}
KEY_REDO = {"r", "\x1b[D"}
KEY_QUIT = {"q", "\x1b", "\x03"}


def read_key(fd: int, timeout: float) -> str | None:
    """One key from ``fd`` (arrow keys as their escape sequence), or None after ``timeout``."""
    ready, _, _ = select.select([fd], [], [], timeout)
    if not ready:
        return None
    data = os.read(fd, 1)
    if not data:
        raise EOFError
    key = data.decode(errors="replace")
    if key == "\x1b":
        more, _, _ = select.select([fd], [], [], 0.05)
        if more:
            key += os.read(fd, 2).decode(errors="replace")
    return key


class TeachSession:
    """The episode loop, calling the recorder's services through a node."""

    def __init__(self, node: Any, executor: Any, args: argparse.Namespace) -> None:
        from std_srvs.srv import Trigger

        from hiro_interfaces.srv import StartEpisode, StopEpisode
        from hiro_msgs_py import topics as T

        self.node, self.executor, self.args = node, executor, args
        self.start_cli = node.create_client(StartEpisode, T.START_EPISODE)
        self.stop_cli = node.create_client(StopEpisode, T.STOP_EPISODE)
        self.discard_cli = node.create_client(Trigger, T.DISCARD_EPISODE)
        self.StartEpisode, self.StopEpisode, self.Trigger = StartEpisode, StopEpisode, Trigger
        self.recorded = 0
        self.success = True
        self.episode_start = 0.0

    def say(self, text: str) -> None:
        sys.stdout.write(text.replace("\n", "\r\n") + "\r\n")
        sys.stdout.flush()

    def call(self, client: Any, request: Any, timeout: float = 30.0) -> Any:
        deadline = time.monotonic() + timeout
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"service {client.srv_name} not available (is the recorder running? `ros2 run hiro_teach recorder`)"
                )
            self.executor.spin_once(timeout_sec=0.05)
        future = client.call_async(request)
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"service {client.srv_name} did not answer")
            self.executor.spin_once(timeout_sec=0.01)
        return future.result()

    def start(self) -> bool:
        req = self.StartEpisode.Request(task=self.args.task, operator_name=self.args.operator, notes=self.args.notes)
        res = self.call(self.start_cli, req)
        if not res.success:
            self.say(f"teach: cannot start an episode: {res.message}")
            return False
        self.success = True
        self.episode_start = time.monotonic()
        self.say(
            f"recording episode {res.episode_index:04d} ({self.args.task or 'no task'}) -> "
            f"{res.bag_path}\n  [n/space/->] next  [f] mark failed  [r/<-] discard & redo  "
            "[q/Esc] stop & quit"
        )
        return True

    def stop(self) -> None:
        res = self.call(self.stop_cli, self.StopEpisode.Request(success_label=self.success))
        label = "success" if self.success else "failure"
        if res.success:
            self.recorded += 1
            self.say(
                f"saved episode {res.episode_index:04d} ({label}): {res.message_count} "
                f"messages, {res.dropped_count} dropped"
            )
        else:
            self.say(f"teach: stop failed: {res.message}")

    def discard(self) -> None:
        res = self.call(self.discard_cli, self.Trigger.Request())
        self.say(f"discarded: {res.message}" if res.success else f"teach: discard failed: {res.message}")

    def done(self) -> bool:
        return bool(self.args.num_episodes) and self.recorded >= self.args.num_episodes

    def run(self, fd: int) -> int:
        if not self.start():
            return 1
        while True:
            self.executor.spin_once(timeout_sec=0)
            try:
                key = read_key(fd, 0.05)
            except EOFError:
                key = "q"
            timed_out = (
                self.args.episode_time_s > 0 and time.monotonic() - self.episode_start > self.args.episode_time_s
            )
            if key in KEY_NEXT or (key is None and timed_out):
                self.stop()
                if self.done():
                    self.say(f"recorded {self.recorded} episodes; bye")
                    return 0
                if not self.start():
                    return 1
            elif key in KEY_FAIL:
                self.success = not self.success
                self.say(f"  episode marked {'success' if self.success else 'failure'}")
            elif key in KEY_REDO:
                self.discard()
                if not self.start():
                    return 1
            elif key in KEY_QUIT:
                self.stop()
                self.say(f"recorded {self.recorded} episodes; bye")
                return 0


def main(argv: Sequence[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    all_args = list(sys.argv[1:] if argv is None else argv)
    own = all_args[: all_args.index("--ros-args")] if "--ros-args" in all_args else all_args
    parser = argparse.ArgumentParser(prog="teach", description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="", help="task name stored in every episode")
    parser.add_argument("--operator", default="", help="who teaches")
    parser.add_argument("--notes", default="")
    parser.add_argument("--num-episodes", type=int, default=0, help="quit after N (0 = never)")
    parser.add_argument(
        "--episode-time-s", type=float, default=0.0, help="next episode automatically after this long (0 = never)"
    )
    args = parser.parse_args(own)
    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd) if os.isatty(fd) else None
    rclpy.init(args=all_args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("teach")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if old is not None:
            tty.setcbreak(fd)
            attrs = termios.tcgetattr(fd)
            attrs[3] &= ~termios.ISIG  # Ctrl-C arrives as a key: stop the episode cleanly
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        return TeachSession(node, executor, args).run(fd)
    except TimeoutError as err:
        print(f"teach: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        if old is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
