"""``bench/soak.py``: its growth figure and /diagnostics bookkeeping (pure, ``bench/soak_metrics.py``),
the header-stamp gap count (``bench/soak_bags.py``), and the 2-minute
soak of the whole pipeline (sim realtime, recorder + wearer, policy, fk_server as installed
executables over real DDS), which must meet the soak's goals: growth of RSS, open fds and
threads < 5 % after minute 1, nothing dropped or lost, every episode bag read back whole."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"
SOAK = BENCH / "soak.py"


@pytest.fixture(scope="module")
def soak() -> ModuleType:
    spec = importlib.util.spec_from_file_location("soak_bench", SOAK)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def soak_metrics(soak: ModuleType) -> ModuleType:
    """``bench/soak_metrics.py``, as ``soak.py`` imports it (it puts ``bench/`` on sys.path)."""
    return importlib.import_module("soak_metrics")


@pytest.fixture(scope="module")
def soak_bags(soak: ModuleType) -> ModuleType:
    """``bench/soak_bags.py``, as ``soak.py`` imports it."""
    return importlib.import_module("soak_bags")


def test_growth_is_measured_from_minute_one(soak_metrics: ModuleType) -> None:
    times = [0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120]
    warm_up = [50, 70, 90, 95, 99, 100, 100, 100, 101, 100, 100, 103, 101]  # fast start, then flat
    assert soak_metrics.growth(times, warm_up) == pytest.approx(101 / 100 - 1)
    leak = [100 + 2 * t for t in times]  # medians 240 (60..80 s) and 320 (100..120 s)
    assert soak_metrics.growth(times, leak) == pytest.approx(320 / 240 - 1)
    fds = [18, 19, 19, 19, 18, 19, 19, 18, 19, 19, 19, 18, 18]  # a bag file open while recording
    assert soak_metrics.growth(times, fds, summary=max) == 0.0
    assert soak_metrics.growth(times, fds) == pytest.approx(18 / 19 - 1)  # medians would see a change
    with pytest.raises(ValueError, match="growth needs 6"):
        soak_metrics.growth(times[:10], leak[:10])
    with pytest.raises(ValueError, match="undefined"):
        soak_metrics.growth(times, [0] * len(times))


def test_diagnostics_counts_add_up_over_episodes(soak_metrics: ModuleType) -> None:
    log = soak_metrics.DiagnosticsLog()
    status = soak_metrics.RECORDER_STATUS
    log.note(status, 0, {"episode": "-", "dropped /joint_states": "9"})  # idle: not an episode
    log.note(
        status,
        1,
        {"episode": "0", "written /joint_states": "100", "dropped /joint_states": "1", "lost_dds /joint_states": "0"},
    )
    log.note(
        status,
        1,
        {"episode": "0", "written /joint_states": "250", "dropped /joint_states": "2", "lost_dds /joint_states": "3"},
    )
    log.note(
        status,
        0,
        {"episode": "1", "written /joint_states": "40", "dropped /joint_states": "0", "lost_dds /joint_states": "1"},
    )
    log.note(soak_metrics.POLICY_STATUS, 0, {"images_received": "7"})
    log.note("sim: something else", 0, {"episode": "3", "dropped /joint_states": "50"})
    assert log.per_topic(log.written) == {"/joint_states": 290}
    assert log.per_topic(log.dropped) == {"/joint_states": 2}
    assert log.per_topic(log.lost) == {"/joint_states": 4}
    assert log.recorder_reports == 4 and log.policy == {"images_received": "7"}


def test_the_soak_refuses_a_run_too_short_to_measure(soak: ModuleType) -> None:
    with pytest.raises(SystemExit):
        soak.parse_args(["--minutes", "1"])


@pytest.mark.slow
@pytest.mark.e2e
@pytest.mark.timeout(1200)
def test_two_minute_soak_meets_its_goals(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, str(SOAK), "--minutes", "2", "--out", str(tmp_path / "soak"), "--report-dir", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=1100,
        stdin=subprocess.DEVNULL,
    )
    print(out.stdout[-6000:])
    assert out.returncode == 0, out.stdout[-6000:]
    figures = {f["name"]: f for f in json.loads((tmp_path / "soak.json").read_text())["figures"]}
    growth = [f for name, f in figures.items() if name.endswith("growth after minute 1")]
    nodes = {name.split()[0] for name in figures if name.endswith("growth after minute 1")}
    assert nodes == {"sim", "recorder", "fk_server", "policy", "wearer"}
    assert len(growth) == 15 and all(f["met"] and f["value"] < 0.05 for f in growth), growth
    lost = figures["messages dropped or lost (reliable topics)"]
    assert lost["value"] == 0 and lost["baseline_value"] > 10_000, lost
    bags = figures["episode bags read back whole"]
    assert bags["met"] and bags["value"] == bags["baseline_value"] >= 3, bags
    assert figures["policy images received"]["value"] > 0
    assert figures["fk_server fingertip_poses received by the soak"]["value"] > 0


def test_missing_messages_are_counted_from_header_stamps(soak_bags: ModuleType) -> None:
    period = 5_000_000  # 200 Hz
    jittered = [0, 4_000_000, 10_000_000, 14_000_000, 20_000_000]  # one physics step of jitter
    assert soak_bags.missing_by_stamps(jittered, period) == 0
    assert soak_bags.missing_by_stamps([0, 5_000_000, 20_000_000, 25_000_000], period) == 2
    assert soak_bags.missing_by_stamps([], period) == 0
