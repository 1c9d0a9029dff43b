"""Bad files for the untrusted-file tests, made for real in a test's folder, and a runner.

Every factory starts from a good file of the project's own kind (a checkpoint written by
``hiro_bc.checkpoint``, a bag written by ``hiro_teach.episode_writer``, the installed
calibration) and damages it the way a user's disk, an edit or an attacker would.  A payload
file carries a ``marker`` path that loading it unsafely creates: the tests prove that the
executables leave no such mark, and that an unsafe load of the same file does.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml

from hiro_bc import synthetic
from hiro_msgs_py import topics
from hiro_teach import bag_io
from hiro_teach.episode_writer import EpisodeWriter, TopicSpec

SIM_TASK_KEY = "task"


@dataclass(frozen=True)
class BadFile:
    """A damaged file, the reason an executable must give (regex), and its payload's mark."""

    name: str
    path: Path
    reason: str
    marker: Path | None = None


def run_to_exit(
    start_exe: Callable[..., Any], package: str, exe: str, args: list[str], timeout: float = 120.0
) -> tuple[int, str]:
    """Start an installed executable (the harness's ``start_exe``) and wait until it exits."""
    proc = start_exe(package, exe, args)
    try:
        code = proc.popen.wait(timeout)
    except Exception as err:  # subprocess.TimeoutExpired: it did not refuse, it ran on
        raise AssertionError(f"{package} {exe} {args} still running after {timeout} s:\n{proc.tail()}") from err
    return int(code), proc.output()


def assert_refused(bad: BadFile, code: int, output: str, exe: str) -> None:
    """``exe`` exited non-zero on ``bad``, gave its reason, no traceback, and left no mark."""
    assert code != 0, f"{exe} accepted {bad.name} ({bad.path}):\n{output[-3000:]}"
    assert re.search(bad.reason, output), f"{exe} on {bad.name}: reason not given:\n{output[-3000:]}"
    assert "Traceback" not in output, f"{exe} on {bad.name}: a traceback, not a refusal:\n{output}"
    if bad.marker is not None:
        assert not bad.marker.exists(), f"{exe} ran the payload in {bad.path}"


# -- checkpoints -----------------------------------------------------------------------------


class OpenOnUnpickle:
    """Unpickling this runs ``open(marker, "w")``: what an attacker's checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        return (open, (str(self.marker), "w"))


def bad_checkpoints(good: Path, folder: Path) -> list[BadFile]:
    """From a real checkpoint: a pickle payload, a truncated file, other preprocessing, another
    action (steps of 2 degrees instead of the 1 degree that ``joint_step`` carries)."""
    folder.mkdir(parents=True, exist_ok=True)
    payload = torch.load(good, map_location="cpu", weights_only=True)
    evil = folder / "evil.pt"
    marker = folder / "pwned_by_checkpoint"
    torch.save({**payload, "hook": OpenOnUnpickle(marker)}, evil)
    truncated = folder / "truncated.pt"
    data = good.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])

    def with_meta(name: str, **changes: Any) -> Path:
        meta = json.loads(payload["meta_json"])
        for key, value in changes.items():
            meta[key] = {**meta[key], **value}
        path = folder / name
        torch.save({**payload, "meta_json": json.dumps(meta)}, path)
        return path

    hsv = with_meta("hsv.pt", preprocessing={"color": "cv2.COLOR_RGB2HSV uint8"})
    two_deg = with_meta("two_degree_steps.pt", label_rule={"step_rad": math.radians(2.0)})
    return [
        BadFile("pickle payload", evil, r"refused to load \(UnpicklingError", marker),
        BadFile("truncated", truncated, r"refused to load"),
        BadFile(
            "other preprocessing",
            hsv,
            r"preprocessing differs: color: checkpoint "
            r"'cv2.COLOR_RGB2HSV uint8'",
        ),
        BadFile("other action", two_deg, r"steps of 0\.0349\d* rad|label rule .*0\.0349"),
    ]


# -- bags ------------------------------------------------------------------------------------


def sim_diagnostics_cdr(task: str) -> bytes:
    """One ``/diagnostics`` message as the simulator publishes it (hardware id ``mujoco``)."""
    store = bag_io.make_typestore()
    t = store.types
    status = t["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0,
        name="sim: simulated hand",
        message="simulating, TEACH",
        hardware_id="mujoco",
        values=[
            t["diagnostic_msgs/msg/KeyValue"](key=SIM_TASK_KEY, value=task),
            t["diagnostic_msgs/msg/KeyValue"](key="mode", value="TEACH"),
        ],
    )
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="")
    msg = t["diagnostic_msgs/msg/DiagnosticArray"](header=header, status=[status])
    return bytes(store.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))


def write_sim_episode(
    path: Path,
    *,
    index: int,
    task: str = "cup",
    sim_task: str | None = None,
    drop: tuple[str, ...] = (),
    n_frames: int = 24,
) -> Path:
    """An episode as the recorder writes one in the simulator (``EpisodeWriter``): the
    synthetic demonstration's camera and joint_states, plus the simulator's ``/diagnostics``
    naming ``sim_task`` (default: ``task``) once a second.  ``drop``: topics left out."""
    source = synthetic.write_episode(
        path.with_name(path.name + ".source"), n_frames=n_frames, task=task, episode_index=index
    )
    writer = EpisodeWriter(
        path,
        fsync=False,
        custom_data=bag_io.EpisodeMetadata(
            task=task, operator="test", episode_index=index, success="true"
        ).to_custom_data(),
    )
    writer.open()
    diag = sim_diagnostics_cdr(sim_task or task)
    with bag_io.open_episode(source) as episode:
        messages = list(episode.messages(raw=True))
    if topics.DIAGNOSTICS not in drop:
        writer.add_topic(TopicSpec(topics.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray"))
    next_diag = messages[0].log_time_ns
    for m in messages:
        if m.topic.lstrip("/") in drop:
            continue
        if topics.DIAGNOSTICS not in drop and m.log_time_ns >= next_diag:
            writer.write(topics.DIAGNOSTICS, m.log_time_ns, diag)
            next_diag += 1_000_000_000
        writer.add_topic(TopicSpec(m.topic, m.msgtype))
        writer.write(m.topic, m.log_time_ns, m.raw)
    writer.close()
    shutil.rmtree(source)
    return path


def truncate_storage(bag: Path) -> Path:
    """Cut the bag's storage file in half (a copy that stopped mid-way, a full disk)."""
    storage = next(bag.glob("*.mcap"))
    data = storage.read_bytes()
    storage.write_bytes(data[: len(data) // 2])
    return bag


def yaml_payload(marker: Path) -> str:
    """YAML that creates ``marker`` when loaded with ``yaml.unsafe_load`` (never safe_load)."""
    return f"!!python/object/apply:builtins.open [{str(marker)!r}, w]"


def poison_metadata(bag: Path, marker: Path) -> Path:
    """Put a code-running YAML tag into the bag's metadata.yaml custom_data."""
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    assert "hiro.task: cup" in text, text
    meta.write_text(text.replace("hiro.task: cup", f"hiro.task: {yaml_payload(marker)}"))
    return bag


def undercount_images(bag: Path) -> Path:
    """metadata.yaml claims 1 camera image: fewer than the storage file holds."""
    meta = bag / "metadata.yaml"
    data = yaml.safe_load(meta.read_text())
    info = data["rosbag2_bagfile_information"]
    for entry in info["topics_with_message_count"]:
        if entry["topic_metadata"]["name"].endswith(topics.CAMERA_IMAGE):
            entry["message_count"] = 1
    meta.write_text(yaml.safe_dump(data, sort_keys=False))
    return bag


# -- calibration -----------------------------------------------------------------------------


def bad_calibrations(good: Path, folder: Path) -> list[BadFile]:
    """From the installed calibration: NaN, inf, zero and negative scale, a sign of 0.5, a
    missing joint, an impossible adc_bits, a truncated file, and a code-running YAML tag."""
    folder.mkdir(parents=True, exist_ok=True)
    text = good.read_text()
    base = yaml.safe_load(text)
    out: list[BadFile] = []

    def edit(name: str, reason: str, change: Callable[[dict[str, Any]], None]) -> None:
        data = yaml.safe_load(text)
        change(data["hiro_calibration"])
        path = folder / f"{name.replace(' ', '_')}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        out.append(BadFile(name, path, reason))

    first = next(iter(base["hiro_calibration"]["joints"]))

    def joint(field: str, value: Any) -> Callable[[dict[str, Any]], None]:
        return lambda body: body["joints"][first].__setitem__(field, value)

    edit("nan offset", r"calibration offset must be finite", joint("offset", math.nan))
    edit("inf scale", r"calibration scale must be finite", joint("scale", math.inf))
    edit("zero scale", r"calibration scale must be > 0", joint("scale", 0.0))
    edit("negative scale", r"calibration scale must be > 0", joint("scale", -0.001))
    edit("half sign", r"calibration sign must be \+1 or -1", joint("sign", 0.5))
    edit("text offset", r"numeric offset, scale, sign", joint("offset", "2048 counts"))
    edit("missing joint", rf"missing joints \['{first}'\]", lambda body: body["joints"].pop(first))
    edit("adc bits", r"adc_bits must be an integer in \[1, 24\], got 99", lambda body: body.__setitem__("adc_bits", 99))
    edit("version", r"calibration version 7", lambda body: body.__setitem__("version", 7))
    truncated = folder / "truncated.yaml"
    truncated.write_text(text[: len(text) // 2])
    out.append(BadFile("truncated", truncated, r"cannot read calibration|missing joints"))
    marker = folder / "pwned_by_yaml"
    evil = folder / "evil.yaml"
    evil.write_text(f"hiro_calibration: {yaml_payload(marker)}\n")
    out.append(BadFile("yaml payload", evil, r"cannot read calibration .*python/object", marker))
    return out
