"""Make a bag left behind by a killed recorder readable again (pure, no rclpy).

A killed MCAP bag has every flushed chunk but no summary, footer or ``metadata.yaml``; a killed
sqlite3 bag has every committed transaction but no ``metadata.yaml``.  :func:`recover_episode`
streams what is readable (the ``mcap`` package's stream reader stops at the torn tail; sqlite3
rolls back the uncommitted transaction) into a new, finalised bag of the same storage, with the
custom data from the recorder's sidecar plus ``hiro.recovered: "true"``.  The killed file is
kept next to it as ``<name>.killed``; nothing is overwritten.

Crash-safe itself: the new bag is written under ``<session>/.recover_tmp/`` and moved in with
renames, ``metadata.yaml`` last; running ``recover`` again after an interruption resumes.
"""

from __future__ import annotations

import shutil
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hiro_teach.bag_io import (
    KILLED_SUFFIX,
    META_PREFIX,
    SIDECAR_NAME,
    STORAGE_SUFFIXES,
    make_typestore,
    read_sidecar,
    storage_files,
)
from hiro_teach.errors import BagError

TMP_DIR_NAME = ".recover_tmp"


@dataclass
class RecoveryReport:
    """What ``recover`` got back: counts per topic, time span (ns), the torn tail's size."""

    path: Path
    storage: str
    message_count: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    first_ns: int = 0
    last_ns: int = 0
    unreadable_tail: str = ""

    def summary(self) -> str:
        span = (self.last_ns - self.first_ns) / 1e9 if self.message_count else 0.0
        tail = f"; stopped at: {self.unreadable_tail}" if self.unreadable_tail else ""
        return (
            f"{self.path}: recovered {self.message_count} messages over {span:.2f} s "
            f"({', '.join(f'{t}={n}' for t, n in sorted(self.counts.items()))}){tail}"
        )


def _killed_source(bag_dir: Path) -> Path:
    """The storage file to recover from (a ``.killed`` copy left by an interrupted recover)."""
    killed = sorted(
        p for p in bag_dir.glob(f"*{KILLED_SUFFIX}") if Path(p.name[: -len(KILLED_SUFFIX)]).suffix in STORAGE_SUFFIXES
    )
    if killed:
        return killed[0]
    files = storage_files(bag_dir)
    if not files:
        raise BagError(bag_dir, "no .mcap or .db3 storage file to recover")
    if len(files) > 1:
        raise BagError(bag_dir, f"several storage files {[p.name for p in files]}; expected one")
    return files[0]


def recover_episode(bag_dir: Path | str) -> RecoveryReport:
    """Recover the killed bag ``bag_dir`` in place; return what came back.

    Raises BagError when ``bag_dir`` is finalised already (nothing to do), has no storage
    file, or its file is not MCAP/sqlite3 at all.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(bag_dir, "not a bag directory")
    if (bag_dir / "metadata.yaml").is_file():
        raise BagError(bag_dir, "already finalised (has metadata.yaml); nothing to recover")
    source = _killed_source(bag_dir)
    storage = STORAGE_SUFFIXES[Path(source.name.removesuffix(KILLED_SUFFIX)).suffix]
    custom: dict[str, str] = {}
    if (bag_dir / SIDECAR_NAME).is_file():
        custom = {str(k): str(v) for k, v in (read_sidecar(bag_dir).get("custom_data") or {}).items()}
    custom[f"{META_PREFIX}recovered"] = "true"
    custom.setdefault(f"{META_PREFIX}success", "unknown")

    tmp_root = bag_dir.parent / TMP_DIR_NAME
    tmp_bag = tmp_root / bag_dir.name
    if tmp_bag.exists():
        shutil.rmtree(tmp_bag)
    tmp_root.mkdir(exist_ok=True)
    report = RecoveryReport(bag_dir, storage)
    writer = Writer(
        tmp_bag,
        version=Writer.VERSION_LATEST,
        storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3,
    )
    writer.open()
    try:
        if storage == "mcap":
            _copy_mcap(source, writer, report)
        else:
            _copy_sqlite(source, writer, report)
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(tmp_bag, ignore_errors=True)
        raise

    # Move in: keep the killed file, then the new storage file, then metadata.yaml.
    if not source.name.endswith(KILLED_SUFFIX):
        journal = source.with_name(source.name + "-journal")
        if journal.exists():  # a hot sqlite journal must not sit next to the new database
            journal.rename(journal.with_name(journal.name + KILLED_SUFFIX))
        source = source.rename(source.with_name(source.name + KILLED_SUFFIX))
    for new_file in storage_files(tmp_bag):
        new_file.rename(bag_dir / new_file.name)
    (tmp_bag / "metadata.yaml").rename(bag_dir / "metadata.yaml")
    (bag_dir / SIDECAR_NAME).unlink(missing_ok=True)
    shutil.rmtree(tmp_bag, ignore_errors=True)
    try:
        tmp_root.rmdir()
    except OSError:
        pass
    return report


def _add(writer: Any, conns: dict[Any, Any], key: Any, topic: str, msgtype: str, qos: list[Any], source: Path) -> None:
    store = make_typestore()
    if msgtype not in store.fielddefs:
        raise BagError(source, f"unknown message type {msgtype!r} on topic {topic!r}")
    conns[key] = writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=qos)


def _note(report: RecoveryReport, topic: str, log_time: int) -> None:
    if report.message_count == 0:
        report.first_ns = log_time
    report.message_count += 1
    report.counts[topic] = report.counts.get(topic, 0) + 1
    report.first_ns = min(report.first_ns, log_time)
    report.last_ns = max(report.last_ns, log_time)


def _copy_mcap(source: Path, writer: Any, report: RecoveryReport) -> None:
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2.metadata import parse_qos

    schemas: dict[int, str] = {}
    conns: dict[int, Any] = {}
    topics: dict[int, str] = {}
    with source.open("rb") as stream:
        head = stream.read(8)
        if head != b"\x89MCAP0\r\n":
            raise BagError(source, "not an MCAP file (bad magic)")
        stream.seek(0)
        reader = StreamReader(stream, record_size_limit=1 << 30)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    if record.id in conns:
                        continue
                    msgtype = schemas.get(record.schema_id)
                    if msgtype is None:
                        raise BagError(source, f"channel {record.topic!r} has no schema")
                    qos = parse_qos(record.metadata.get("offered_qos_profiles", "") or [])
                    _add(writer, conns, record.id, record.topic, msgtype, qos, source)
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    conn = conns.get(record.channel_id)
                    if conn is None:
                        raise BagError(source, f"message on unknown channel {record.channel_id}")
                    writer.write(conn, record.log_time, record.data)
                    _note(report, topics[record.channel_id], record.log_time)
        except BagError:
            raise
        except Exception as err:  # the torn tail: EndOfFile, bad lengths, bad chunk data
            report.unreadable_tail = f"{type(err).__name__} at byte {stream.tell()}"


def _copy_sqlite(source: Path, writer: Any, report: RecoveryReport) -> None:
    from rosbags.rosbag2.metadata import parse_qos

    # sqlite rolls a hot journal back on open; work on a copy so the killed file stays as it was.
    work = source.with_name(source.name + ".work.db3")
    shutil.copyfile(source, work)
    journal = source.with_name(source.name.removesuffix(KILLED_SUFFIX) + "-journal")
    if not journal.exists():
        journal = journal.with_name(journal.name + KILLED_SUFFIX)
    if journal.exists():
        shutil.copyfile(journal, work.with_name(work.name + "-journal"))
    try:
        db = sqlite3.connect(f"file:{work}", uri=True)
        try:
            rows = db.execute("SELECT id, name, type, offered_qos_profiles FROM topics").fetchall()
            conns: dict[int, Any] = {}
            names: dict[int, str] = {}
            for topic_id, name, msgtype, qos in rows:
                _add(writer, conns, topic_id, name, msgtype, parse_qos(qos or []), source)
                names[topic_id] = name
            for topic_id, timestamp, data in db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id"):
                writer.write(conns[topic_id], timestamp, data)
                _note(report, names[topic_id], timestamp)
        finally:
            db.close()
    except sqlite3.DatabaseError as err:
        raise BagError(source, f"not a readable sqlite3 bag ({err})") from None
    finally:
        work.unlink(missing_ok=True)
        work.with_name(work.name + "-journal").unlink(missing_ok=True)
