"""Fixtures of hiro_bc's tests: synthetic demonstrations written as real bags, tiny checkpoints."""

from __future__ import annotations

from pathlib import Path

import pytest

from hiro_bc import synthetic


@pytest.fixture(scope="session")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recording folder in hiro_teach's layout: one MCAP session of 4 successful cup episodes,
    one sqlite3 session (relative topic names) with one successful episode, and a failed one."""
    root = tmp_path_factory.mktemp("recordings")
    synthetic.write_session(root, "session_a", n_episodes=4, n_frames=24)
    b = root / "session_b"
    b.mkdir()
    synthetic.write_episode(
        b / "episode_0000", n_frames=24, storage="sqlite3", episode_index=0, topic_prefix=""
    )  # relative topic names
    synthetic.write_episode(b / "episode_0001", n_frames=24, success="false", episode_index=1)
    return root
