"""Untrusted bags given to the installed ``train`` and ``replay``, untrusted calibration YAML
given to ``driver`` and ``sim``: each refused at start with the reason and a non-zero exit, and
nothing of a YAML payload executed (the same file, loaded unsafely here, does leave its mark).

Bags are written by the recorder's own writer (``hiro_teach.episode_writer``) as an episode
recorded in the simulator looks (camera, joint_states, the simulator's ``/diagnostics``), then
damaged; the calibrations derive from the installed one.  Each test's control gives the same
executable a good file and sees it get past loading it.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tests.untrusted import (
    BadFile,
    assert_refused,
    bad_calibrations,
    poison_metadata,
    run_to_exit,
    truncate_storage,
    undercount_images,
    write_sim_episode,
)

pytestmark = pytest.mark.e2e


def assert_yaml_payload_is_live(bad: BadFile, text: str) -> None:
    """The refusal can fail: the same YAML, loaded unsafely, runs its code."""
    assert bad.marker is not None and not bad.marker.exists()
    yaml.unsafe_load(text)
    assert bad.marker.exists()


def bad_bags(folder: Path) -> list[BadFile]:
    """A truncated MCAP, a bag without camera images, one without joint_states, one whose
    metadata names another task than the simulator recorded in it ran, one whose metadata
    counts fewer images than it holds, and one whose metadata.yaml carries a code-running tag.
    Each lies in a session of its own, ``<name>/episode_0000``."""

    def episode(name: str, **kwargs: object) -> Path:
        (folder / name).mkdir(parents=True)
        return write_sim_episode(folder / name / "episode_0000", index=0, **kwargs)  # type: ignore[arg-type]

    marker = folder / "pwned_by_metadata"
    return [
        BadFile(
            "truncated mcap",
            truncate_storage(episode("truncated")),
            r"truncated/episode_0000: cannot open bag: ReaderError: File end magic is invalid",
        ),
        BadFile(
            "no camera topic", episode("no_camera", drop=("camera/image_raw",)), r"no topic 'camera/image_raw' in bag"
        ),
        BadFile("no joint_states topic", episode("no_joints", drop=("joint_states",)), r"no topic 'joint_states'"),
        BadFile(
            "task lie",
            episode("task_lie", task="cup", sim_task="wire_ball"),
            r"metadata says task 'cup' but the simulator recorded in it ran 'wire_ball'",
        ),
        BadFile(
            "image count lie",
            undercount_images(episode("count_lie")),
            r"holds more camera images than its metadata.yaml counts \(1\)",
        ),
        BadFile(
            "metadata payload",
            poison_metadata(episode("poisoned"), marker),
            r"invalid YAML \(could not determine a constructor for the tag "
            r"'tag:yaml.org,2002:python/object/apply:builtins.open'\)",
            marker,
        ),
    ]


@pytest.mark.slow
def test_train_refuses_bad_bags(tmp_path: Path, start_exe) -> None:
    good = tmp_path / "good"
    good.mkdir()
    for i in range(2):
        write_sim_episode(good / f"episode_{i:04d}", index=i)
    bads = bad_bags(tmp_path / "bad")

    def train(bag: Path, out: Path) -> tuple[int, str]:
        return run_to_exit(
            start_exe,
            "hiro_bc",
            "train",
            [
                "--data",
                str(good),
                str(bag),
                "--out",
                str(out),
                "--epochs",
                "1",
                "--steps-per-epoch",
                "1",
                "--batch-size",
                "8",
                "--threads",
                "1",
                "--val-fraction",
                "0",
                "--cache-dir",
                str(tmp_path / "cache"),
                "--no-progress",
            ],
            timeout=240,
        )

    for bad in bads:
        out = tmp_path / f"run_{bad.path.parent.name}"
        code, output = train(bad.path, out)
        assert_refused(bad, code, output, "train")
        assert output.lstrip().startswith("train: "), output
        assert not (out / "last.pt").exists()
    # control: the same good episodes with a good third one train to a checkpoint
    (tmp_path / "third").mkdir()
    third = write_sim_episode(tmp_path / "third" / "episode_0000", index=0)
    code, output = train(third, tmp_path / "run_good")
    assert code == 0 and "from 3 episodes" in output, output
    assert (tmp_path / "run_good" / "last.pt").is_file()
    payload = bads[-1]
    assert_yaml_payload_is_live(payload, (payload.path / "metadata.yaml").read_text())


def test_replay_refuses_bad_bags(tmp_path: Path, start_exe) -> None:
    bads = [
        b
        for b in bad_bags(tmp_path / "bad")
        if b.name in ("truncated mcap", "no joint_states topic", "metadata payload")
    ]
    for bad in bads:
        code, output = run_to_exit(
            start_exe, "hiro_teach", "replay", ["--ros-args", "-p", f"bag:={bad.path}", "-p", "wait_s:=1.0"]
        )
        assert_refused(bad, code, output, "replay")
        assert "cannot start" in output
    # control: a good bag is read; with no driver or simulator running replay stops for that
    (tmp_path / "good").mkdir()
    good = write_sim_episode(tmp_path / "good" / "episode_0000", index=0)
    code, output = run_to_exit(
        start_exe, "hiro_teach", "replay", ["--ros-args", "-p", f"bag:={good}", "-p", "wait_s:=1.0"]
    )
    assert code == 1 and "no joint_states publisher" in output, output
    payload = bads[-1]
    assert_yaml_payload_is_live(payload, (payload.path / "metadata.yaml").read_text())


def default_calibration() -> Path:
    from hiro_driver.calibration import default_calibration_path

    return default_calibration_path()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("package", "exe", "args", "ready"),
    [
        ("hiro_driver", "driver", ["-p", "port:=/dev/null/no_such_port"], r"driver on /dev/null"),
        ("hiro_sim", "sim", ["-p", "time_mode:=fast", "-p", "camera_rate_hz:=0.0"], r"sim ready"),
    ],
    ids=["driver", "sim"],
)
def test_calibration_refused(package: str, exe: str, args: list[str], ready: str, tmp_path: Path, start_exe) -> None:
    bads = bad_calibrations(default_calibration(), tmp_path / "bad")
    for bad in bads:
        code, output = run_to_exit(
            start_exe, package, exe, ["--ros-args", "-p", f"calibration_file:={bad.path}", *args]
        )
        assert_refused(bad, code, output, exe)
        assert "cannot start" in output
    good = start_exe(
        package,
        exe,
        ["--ros-args", "-p", f"calibration_file:={default_calibration()}", *args],
        ready=ready,
        timeout=120,
    )
    assert good.running()
    payload = bads[-1]
    assert_yaml_payload_is_live(payload, payload.path.read_text())
