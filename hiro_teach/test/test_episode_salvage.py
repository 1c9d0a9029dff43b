"""Pure, on a real 8 MiB tmpfs (``small_disk`` of test_bag_io): an :class:`EpisodeWriter` that
hits a full disk is cut back to its last flush and finalised there: readable, every message in
it intact, the cut-off ones counted (both storages).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from test_bag_io import IMG, JS, img_bytes, js_bytes, small_disk

from hiro_teach import bag_io
from hiro_teach.episode_writer import EpisodeWriter, TopicSpec
from hiro_teach.errors import DiskFullError, RecorderError
from hiro_teach.output_space import SpaceReserve

__all__ = ["small_disk"]  # the fixture, imported


@pytest.mark.parametrize("flush_every", [3, 0])  # 0: the disk fills before the first flush
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_full_disk_is_salvaged_at_the_last_flush(small_disk: Path, storage: str, flush_every: int) -> None:
    reserve = SpaceReserve(small_disk, reserve_bytes=512 * 1024, min_free_bytes=1024 * 1024)
    reserve.ensure()
    writer = EpisodeWriter(small_disk / "episode_0000", storage=storage, fsync=True, custom_data={"hiro.task": "cup"})
    writer.open()
    writer.add_topic(TopicSpec("/joint_states", JS))
    writer.add_topic(TopicSpec("/camera/image_raw", IMG))
    sent: list[tuple[str, bytes]] = []
    with pytest.raises(DiskFullError, match="disk full.*write failed after") as info:
        for i in range(1000):  # 1000 x 150 kB: more than the whole disk
            data = js_bytes(i, i + 1)
            writer.write("/joint_states", i + 1, data)
            sent.append(("/joint_states", data))
            data = img_bytes(i, i + 1)
            writer.write("/camera/image_raw", i + 1, data)
            sent.append(("/camera/image_raw", data))
            if flush_every and i % flush_every == flush_every - 1:
                writer.flush()
    assert isinstance(info.value.__cause__, (OSError, sqlite3.Error))  # raised from its cause
    assert writer.failed and not writer.is_open
    with pytest.raises(RecorderError, match="not open"):
        writer.write("/joint_states", 0, b"")
    assert reserve.release() == 512 * 1024
    written_before = writer.message_count
    writer.salvage({"hiro.success": "unknown"})
    kept, lost = writer.message_count, sum(writer.lost.values())
    assert lost > 0 and kept + lost == written_before
    assert kept % 6 == 0 and (kept > 0) == bool(flush_every)  # cut exactly at a flush
    with bag_io.open_episode(small_disk / "episode_0000") as ep:
        assert ep.metadata.task == "cup" and ep.storage == storage
        assert ep.message_count == kept == sum(writer.counts.values())
        assert ep.custom_data["hiro.lost_unflushed_count"] == str(lost)
        got = [(m.topic, m.raw) for m in ep.messages(raw=True)]
    assert sorted(got) == sorted(sent[:kept])  # every message intact, none after the flush
    assert not (small_disk / "episode_0000" / bag_io.SIDECAR_NAME).exists()
    print(f"{storage}, flush every {flush_every}: kept {kept}, lost {lost} after the last flush")


def test_a_start_is_refused_with_the_free_and_needed_bytes(small_disk: Path) -> None:
    reserve = SpaceReserve(small_disk, reserve_bytes=512 * 1024, min_free_bytes=8 * 1024 * 1024)
    with pytest.raises(DiskFullError, match=r"bytes free, needs 8388608 beyond the 524288"):
        reserve.ensure()
    assert "disk full" in reserve.problem()
    assert SpaceReserve(small_disk, 512 * 1024, 1024 * 1024).problem() == ""
