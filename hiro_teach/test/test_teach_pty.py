"""The interactive ``teach`` command on a real pty, driving the installed recorder over DDS."""

from __future__ import annotations

import os
import pty
import re
import select
import signal
import subprocess
import time

import numpy as np
import pytest

from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import arrays_to_joint_state
from hiro_teach import bag_io

pytestmark = pytest.mark.e2e


class Pty:
    def __init__(self, argv: list[str]) -> None:
        self.master, slave = pty.openpty()
        self.proc = subprocess.Popen(
            argv,
            stdin=slave,
            stdout=slave,
            stderr=slave,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        os.close(slave)
        self.text = ""

    def expect(self, pattern: str, spin, timeout: float = 20.0) -> str:  # noqa: ANN001
        deadline = time.monotonic() + timeout
        regex = re.compile(pattern)
        while not regex.search(self.text):
            if time.monotonic() > deadline:
                pytest.fail(f"teach did not print {pattern!r}; output:\n{self.text}")
            spin()
            ready, _, _ = select.select([self.master], [], [], 0.01)
            if ready:
                try:
                    self.text += os.read(self.master, 4096).decode(errors="replace")
                except OSError:
                    pass
        return self.text

    def send(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def close(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
        os.close(self.master)


def test_teach_keys_next_fail_redo_quit(ros_node, start_exe, tmp_path):
    from ament_index_python.packages import get_package_prefix
    from sensor_msgs.msg import JointState

    start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={tmp_path}", "-p", "session_name:=t"],
        ready="recorder ready",
    )
    pub = ros_node.node.create_publisher(JointState, T.JOINT_STATES, Q.to_rclpy(Q.STATE_QOS))
    # Discovery first: an episode recorded before the recorder matched this publisher has no
    # joint_states (seen once in a loaded full run: an episode with 0 messages).
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 20)
    seq = [0]

    def spin() -> None:
        seq[0] += 1
        pub.publish(arrays_to_joint_state(np.full(15, seq[0] * 1e-3), stamp_ns=time.time_ns()))
        ros_node.spin_for(0.005)

    exe = os.path.join(get_package_prefix("hiro_teach"), "lib", "hiro_teach", "teach")
    term = Pty([exe, "--task", "cup", "--operator", "bob"])
    try:
        term.expect(r"recording episode 0000", spin)
        for _ in range(40):
            spin()
        term.send("n")  # next: episode 0 saved as success
        term.expect(r"saved episode 0000 \(success\)", spin)
        term.expect(r"recording episode 0001", spin)
        term.send("r")  # discard and redo episode 1
        term.expect(r"discarded", spin)
        term.expect(r"(?s)discarded.*recording episode 0001", spin)
        for _ in range(40):
            spin()
        term.send("f")
        term.expect(r"marked failure", spin)
        term.send("\x1b")  # Esc: stop and quit
        term.expect(r"saved episode 0001 \(failure\)", spin)
        term.expect(r"recorded 2 episodes; bye", spin)
        assert term.proc.wait(10) == 0
    finally:
        term.close()
    episodes = bag_io.list_episodes(tmp_path / "t")
    assert [p.name for p in episodes] == ["episode_0000", "episode_0001"]
    labels = []
    for path in episodes:
        with bag_io.open_episode(path) as ep:
            labels.append((ep.metadata.success, ep.metadata.task, ep.metadata.operator))
            assert ep.topic_info(T.JOINT_STATES).count > 10
    assert labels == [("true", "cup", "bob"), ("false", "cup", "bob")]
