"""``session.yaml``: entries appended as items of its last block list, rewritten whole only for a
new or unreadable file or a replaced index; the result always parses to every entry."""

from __future__ import annotations

from pathlib import Path

import yaml

from hiro_teach import session_file
from hiro_teach.session_file import SESSION_FILE, record_episode


def entries(folder: Path) -> list[dict[str, object]]:
    return list(yaml.safe_load((folder / SESSION_FILE).read_text())["episodes"])


def test_entries_are_appended_and_survive_awkward_text(tmp_path: Path) -> None:
    notes = "first line\n- not an item\nepisodes: not a key"
    for i in range(4):
        record_episode(tmp_path, "mcap", {"index": i, "notes": notes if i == 1 else "", "counts": {"/a": i}})
    data = yaml.safe_load((tmp_path / SESSION_FILE).read_text())
    assert (data["session"], data["storage"]) == (tmp_path.name, "mcap")
    assert [e["index"] for e in data["episodes"]] == [0, 1, 2, 3]
    assert data["episodes"][1]["notes"] == notes and data["episodes"][3]["counts"] == {"/a": 3}


def test_an_append_does_not_read_the_index_back(tmp_path: Path, monkeypatch) -> None:
    record_episode(tmp_path, "mcap", {"index": 0})

    def no_parse(*_a: object, **_k: object) -> None:
        raise AssertionError("the index was parsed for an append")

    monkeypatch.setattr(session_file.yaml, "safe_load", no_parse)
    for i in range(1, 50):
        record_episode(tmp_path, "mcap", {"index": i})
    monkeypatch.undo()
    assert [e["index"] for e in entries(tmp_path)] == list(range(50))


def test_a_replaced_index_goes_and_appends_go_on(tmp_path: Path) -> None:
    for i in range(3):
        record_episode(tmp_path, "mcap", {"index": i, "label": "stopped"})
    record_episode(tmp_path, "mcap", {"index": 2, "label": "discarded"}, replaces=True)
    record_episode(tmp_path, "mcap", {"index": 3, "label": "stopped"})
    assert [(e["index"], e["label"]) for e in entries(tmp_path)] == [
        (0, "stopped"),
        (1, "stopped"),
        (2, "discarded"),
        (3, "stopped"),
    ]


def test_a_damaged_index_starts_a_new_one(tmp_path: Path) -> None:
    record_episode(tmp_path, "mcap", {"index": 0})
    with (tmp_path / SESSION_FILE).open("a") as f:
        f.write("- index: 1\n  torn: [")  # no final newline: not appended to
    record_episode(tmp_path, "mcap", {"index": 2})
    assert [e["index"] for e in entries(tmp_path)] == [2]


def test_a_long_entry_then_an_append(tmp_path: Path) -> None:
    record_episode(tmp_path, "mcap", {"index": 0, "counts": {f"/topic_{k}": k for k in range(400)}})  # > 4 KiB
    record_episode(tmp_path, "mcap", {"index": 1})
    assert [e["index"] for e in entries(tmp_path)] == [0, 1]
