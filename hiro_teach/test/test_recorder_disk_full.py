"""End to end: the installed recorder over DDS on a real small file system that fills up or
turns read-only, between episodes and in the middle of one.

(a) a 16 MiB tmpfs fills mid-episode: the episode is closed readable at its last flush (every
message in it intact, the rest counted), earlier episodes stay byte-identical, ``/diagnostics``
reports ERROR and ``start_episode`` refuses with the reason until space is freed, then records.
(b) a loop-mounted ext4 image is remounted read-only between episodes, then forced read-only
mid-episode (``errors=remount-ro`` + the kernel's ``trigger_fs_error``): same guarantees; the
bag the read-only folder kept from being finalised is recovered once the folder is writable.

Mounting needs root: CI runs as root, so as root or with HIRO_CI set a failed mount fails the
test; only a non-root run outside CI skips.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from test_recorder_e2e import Publishers, clients, decoded, record, wait_matched

from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_teach import bag_io

pytestmark = pytest.mark.e2e

RECORDER_STATUS = "recorder: recording"
RELIABLE = (T.JOINT_STATES, T.JOINT_STEP)


def _mount_or_fail(cmd: list[str], what: str) -> None:
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        if os.geteuid() == 0 or os.environ.get("HIRO_CI"):
            pytest.fail(f"cannot mount {what}: {out.stderr.strip()}")
        pytest.skip(f"mounting {what} needs root (the test runs in CI, as root)")


def _run(*cmd: str) -> None:
    out = subprocess.run(cmd, capture_output=True, text=True)
    assert out.returncode == 0, f"{' '.join(cmd)}: {out.stderr.strip()}"


@pytest.fixture
def tmpfs_disk(tmp_path: Path) -> Iterator[Path]:
    mnt = tmp_path / "disk"
    mnt.mkdir()
    _mount_or_fail(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(mnt)], "a 16 MiB tmpfs")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


class Ext4Disk:
    """A 16 MiB ext4 image loop-mounted with ``errors=remount-ro``."""

    def __init__(self, tmp_path: Path) -> None:
        self.image = tmp_path / "ext4.img"
        self.mnt = tmp_path / "ext4"
        self.mnt.mkdir()
        with self.image.open("wb") as f:
            f.truncate(16 * 1024 * 1024)
        _run("mkfs.ext4", "-q", "-F", str(self.image))

    def mount(self) -> None:
        _mount_or_fail(
            ["mount", "-o", "loop,errors=remount-ro", str(self.image), str(self.mnt)], "a loop-mounted ext4 image"
        )

    def remount(self, mode: str) -> None:
        _run("mount", "-o", f"remount,{mode}", str(self.mnt))

    def force_read_only(self) -> None:
        """What a failing disk does: the kernel turns the mounted file system read-only, open
        files included (a plain ``remount,ro`` is refused while a file is open for writing)."""
        source = subprocess.run(
            ["findmnt", "-n", "-o", "SOURCE", str(self.mnt)], capture_output=True, text=True, check=True
        ).stdout.strip()
        Path(f"/sys/fs/ext4/{Path(source).name}/trigger_fs_error").write_text("hiro test\n")

    def repair(self) -> None:
        """Unmount (fails if the recorder still holds a file open), fsck, mount read-write."""
        _run("umount", str(self.mnt))
        fsck = subprocess.run(["e2fsck", "-fy", str(self.image)], capture_output=True, text=True)
        assert fsck.returncode in (0, 1), fsck.stdout + fsck.stderr
        self.mount()


@pytest.fixture
def ext4_disk(tmp_path: Path) -> Iterator[Ext4Disk]:
    disk = Ext4Disk(tmp_path)
    disk.mount()
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk.mnt)], check=False)


class Status:
    """The recorder's latest ``/diagnostics`` status: level, message, key/values."""

    def __init__(self, node: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.level, self.message, self.values = -1, "", {}
        node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, self._on_diag, Q.to_rclpy(Q.DIAGNOSTICS_QOS))

    def _on_diag(self, msg: Any) -> None:
        for s in msg.status:
            if s.name == RECORDER_STATUS:
                self.level, self.message = s.level[0], s.message
                self.values = {kv.key: kv.value for kv in s.values}

    def wait(self, ros_node: Any, pred: Any, what: str, timeout: float = 20.0) -> None:
        ok = ros_node.spin_until(lambda: pred(self), timeout)
        assert ok, f"no recorder status with {what}; last: {self.level} {self.message!r}"

    def accounted(self, pubs: Publishers) -> bool:
        """Every message of the reliable topics written, dropped or reported lost in DDS."""
        v = self.values
        return all(
            sum(int(v.get(f"{k} /{t}", "0")) for k in ("written", "dropped", "lost_dds")) == len(pubs.sent[t])
            for t in RELIABLE
        )


def start_recorder(start_exe: Any, out: Path) -> Any:
    return start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={out}", "-p", "session_name:=s1", "-p", "diagnostics_rate_hz:=5.0"],
        ready="recorder ready",
    )


def start(ros_node: Any, start_cli: Any) -> Any:
    from hiro_interfaces.srv import StartEpisode

    return ros_node.call(start_cli, StartEpisode.Request(task="cup", operator_name="alice"))


def stop(ros_node: Any, stop_cli: Any) -> Any:
    from hiro_interfaces.srv import StopEpisode

    return ros_node.call(stop_cli, StopEpisode.Request(success_label=True))


def record_episode(ros_node: Any, pubs: Publishers, status: Status, clis: Any, n: int) -> Any:
    """A whole good episode of ``n`` steps; its stop response."""
    res = start(ros_node, clis[0])
    assert res.success, res.message
    for sent in pubs.sent.values():
        sent.clear()
    record(ros_node, pubs, n)
    status.wait(ros_node, lambda s: s.values.get("written /joint_states") == str(n), f"{n} written")
    res = stop(ros_node, clis[1])
    assert res.success and res.dropped_count == 0, res.message
    return res


def digest(bag: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(bag.iterdir())}


def assert_intact(bag: Path, pubs: Publishers, count: int | None = None) -> int:
    """The bag opens with the project's reader and every message in it is one that was sent,
    in order (the reliable topics a prefix); returns its message count."""
    with bag_io.open_episode(bag) as ep:
        for topic, sent in pubs.sent.items():
            got = decoded(topic, [m.raw for m in ep.messages([topic], raw=True)])
            want = [msg for _, msg in sent]
            if topic in RELIABLE:
                assert got == want[: len(got)], topic
            else:  # best effort: an in-order subsequence
                it = iter(want)
                assert all(any(g == w for w in it) for g in got), topic
        assert count is None or ep.message_count == count
        return ep.message_count


def publish_until(ros_node: Any, pubs: Publishers, status: Status, pred: Any, what: str) -> None:
    for i in range(3000):
        pubs.publish_one(with_image=i % 5 == 0)
        ros_node.spin_for(0.01)
        if pred(status):
            return
    pytest.fail(f"no recorder status with {what}; last: {status.level} {status.message!r}")


def test_disk_full_mid_episode(ros_node, start_exe, tmpfs_disk):  # noqa: ANN001
    start_recorder(start_exe, tmpfs_disk)
    pubs, status = Publishers(ros_node.node), Status(ros_node.node)
    clis = clients(ros_node)
    wait_matched(ros_node, pubs)
    first_count = record_episode(ros_node, pubs, status, clis, 40).message_count
    first = tmpfs_disk / "s1" / "episode_0000"
    first_digest, first_sent = digest(first), {t: list(v) for t, v in pubs.sent.items()}

    filler = tmpfs_disk / "filler"  # leave 5 MiB: room to start (4 MiB), not for the episode
    with filler.open("wb") as f:
        os.posix_fallocate(f.fileno(), 0, shutil.disk_usage(tmpfs_disk).free - 5 * 2**20)
    res = start(ros_node, clis[0])
    assert res.success, res.message
    for sent in pubs.sent.values():
        sent.clear()
    publish_until(ros_node, pubs, status, lambda s: s.level == 2, "ERROR")
    assert status.message.startswith("disk full: ") and "episode_0001" in status.message
    record(ros_node, pubs, 20)  # after the failure: counted as dropped
    status.wait(ros_node, lambda s: s.accounted(pubs), "every reliable message accounted for")
    res = stop(ros_node, clis[1])
    assert not res.success and "disk full" in res.message and "closed readable" in res.message
    refused = start(ros_node, clis[0])
    assert not refused.success and "disk full" in refused.message, refused.message
    assert status.level == 2

    bag = tmpfs_disk / "s1" / "episode_0001"
    n = assert_intact(bag, pubs, res.message_count)
    entry = yaml.safe_load((tmpfs_disk / "s1" / "session.yaml").read_text())["episodes"][-1]
    assert sum(entry["counts"].values()) == n > 0 and res.dropped_count == entry["dropped_count"]
    for topic in RELIABLE:  # nothing lost without a count
        key = "/" + topic
        assert entry["counts"][key] + entry["dropped"].get(key, 0) + entry["dds_lost"].get(key, 0) == len(
            pubs.sent[topic]
        ), topic
    print(f"disk full: episode closed with {n} messages, {res.dropped_count} dropped")
    assert digest(first) == first_digest
    pubs.sent = first_sent
    assert_intact(first, pubs, first_count)

    filler.unlink()  # space returns: accepted again, without restarting the recorder
    status.wait(ros_node, lambda s: s.level < 2 and s.values["error"] == "none", "no ERROR")
    pubs.sent = {t: [] for t in pubs.sent}
    good = record_episode(ros_node, pubs, status, clis, 30)
    assert good.episode_index == 2
    assert_intact(Path(good.bag_path), pubs, good.message_count)


def test_read_only_output_between_and_mid_episode(ros_node, start_exe, ext4_disk):  # noqa: ANN001
    start_recorder(start_exe, ext4_disk.mnt)
    pubs, status = Publishers(ros_node.node), Status(ros_node.node)
    clis = clients(ros_node)
    wait_matched(ros_node, pubs)
    record_episode(ros_node, pubs, status, clis, 40)
    first = ext4_disk.mnt / "s1" / "episode_0000"
    first_digest = digest(first)

    ext4_disk.remount("ro")  # between episodes
    refused = start(ros_node, clis[0])
    assert not refused.success and "not writable" in refused.message, refused.message
    status.wait(ros_node, lambda s: s.level == 2 and "not writable" in s.message, "ERROR")
    ext4_disk.remount("rw")
    status.wait(ros_node, lambda s: s.level < 2, "no ERROR once writable")

    res = start(ros_node, clis[0])  # the disk fails during this one
    assert res.success, res.message
    for sent in pubs.sent.values():
        sent.clear()
    record(ros_node, pubs, 100)
    status.wait(ros_node, lambda s: s.values.get("written /joint_states") == "100", "100 written")
    ros_node.spin_for(1.0)  # flushed (flush_period_s 0.5)
    ext4_disk.force_read_only()
    publish_until(ros_node, pubs, status, lambda s: s.level == 2, "ERROR")
    assert "not writable" in status.message, status.message
    status.wait(ros_node, lambda s: s.accounted(pubs), "every reliable message accounted for")
    res = stop(ros_node, clis[1])
    assert not res.success and "not writable" in res.message and "unfinalised" in res.message
    flushed = res.message_count
    assert flushed >= 100 + 20, res.message  # the reliable messages flushed before the failure
    refused = start(ros_node, clis[0])
    assert not refused.success and "not writable" in refused.message, refused.message
    assert digest(first) == first_digest

    ext4_disk.repair()  # the recorder holds no file open there any more
    status.wait(ros_node, lambda s: s.level < 2, "no ERROR once writable")
    bag = ext4_disk.mnt / "s1" / "episode_0001"
    with pytest.raises(bag_io.NeedsRecoveryError):
        bag_io.open_episode(bag)
    sent_then = {t: list(v) for t, v in pubs.sent.items()}
    res = start(ros_node, clis[0])  # recovers episode 1 first, then records episode 2
    assert res.success and res.episode_index == 2, res.message
    stop(ros_node, clis[1])
    pubs.sent = sent_then
    n = assert_intact(bag, pubs)
    assert n >= flushed, (n, flushed)  # every flushed message came back
    print(f"read-only mid-episode: {n} messages recovered")
    assert digest(first) == first_digest
