"""``soak.py``'s read-back of the episode bags: each bag deserialised whole with
``hiro_teach.bag_io`` (``check_bag`` / ``check_session``, imported when called), its recorder's
dropped / lost counts, and the messages missing from the simulator's fixed-rate streams by their
header stamps (``GAP_TOPICS``, ``missing_by_stamps``: pure).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

GAP_TOPICS = {"/joint_states": "publish_rate_hz", "/camera/image_raw": "camera_rate_hz", "/rail/state": "aux_rate_hz"}
"""Topics the simulator stamps at a fixed rate of simulated time (its YAML's parameter)."""


def nominal_periods_ns() -> dict[str, float]:
    """The period of each GAP_TOPICS topic from the simulator's installed ``config/sim.yaml``."""
    import yaml
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory("hiro_sim")) / "config" / "sim.yaml"
    params = yaml.safe_load(path.read_text())["sim"]["ros__parameters"]
    return {topic: 1e9 / float(params[key]) for topic, key in GAP_TOPICS.items()}


def missing_by_stamps(stamps_ns: Sequence[int], period_ns: float) -> int:
    """Messages missing from a stream stamped every ``period_ns``: each interval longer than
    1.5 periods counts its whole periods less one (the simulator's stamps jitter by a physics
    step, 2 ms, well under half of any period checked)."""
    missing = 0
    for a, b in zip(stamps_ns, stamps_ns[1:], strict=False):
        if b - a > 1.5 * period_ns:
            missing += round((b - a) / period_ns) - 1
    return missing


@dataclass(frozen=True)
class BagCheck:
    """One episode bag read back: messages deserialised against the metadata's count, the
    recorder's own dropped / lost counts of the episode, messages missing by their header
    stamps (GAP_TOPICS, independent of the recorder's counts); ``problem``: "" = read whole."""

    path: Path
    messages: int
    expected: int
    dropped: int
    lost: int
    missing: int
    problem: str


def check_bag(path: Path, periods_ns: dict[str, float]) -> BagCheck:
    from hiro_teach import bag_io
    from hiro_teach.errors import BagError

    try:
        with bag_io.open_episode(path) as episode:
            n = sum(1 for msg in episode.messages() if msg.msg is not None)
            missing = sum(
                missing_by_stamps(episode.header_stamps(t).tolist(), period)
                for t, period in periods_ns.items()
                if episode.resolve_topic(t)
            )
            custom = episode.custom_data
            problem = (
                "" if n == episode.message_count else (f"{n} messages read, metadata says {episode.message_count}")
            )
            return BagCheck(
                path,
                n,
                episode.message_count,
                int(custom.get("hiro.dropped_count", -1)),
                int(custom.get("hiro.dds_lost_count", -1)),
                missing,
                problem,
            )
    except BagError as err:
        return BagCheck(path, 0, 0, 0, 0, 0, str(err))


def check_session(session: Path) -> list[BagCheck]:
    from hiro_teach import bag_io

    periods = nominal_periods_ns()
    return [check_bag(p, periods) for p in bag_io.list_episodes(session)] if session.is_dir() else []
