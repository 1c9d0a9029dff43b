"""The hand description: loading, Table 2, and validation errors that show the bad value."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from hiro_kinematics.errors import HandModelError
from hiro_kinematics.hand_model import (
    default_hand_path,
    hand_model_from_dict,
    load_hand_model,
    matrix_to_rpy,
    rpy_to_matrix,
)
from hiro_msgs_py.joints import FINGER_NAMES, FINGERS_WITH_DIP, JOINT_NAMES

COUPLING = {"r": 0.0035, "l1": 0.01, "l3": 0.004, "s": 0.008}
STRONG_COUPLING = {"r": 0.0045, "l1": 0.011, "l3": 0.0045, "s": 0.009}
SOURCE_YAML = Path(__file__).resolve().parent.parent / "config" / "hand.yaml"


def raw() -> dict:
    return yaml.safe_load(SOURCE_YAML.read_text())


def test_default_is_the_installed_share_file(hand) -> None:
    path = default_hand_path()
    assert path.is_file()
    assert path.read_text() == SOURCE_YAML.read_text()
    assert hand.source == str(path)


def test_middle_finger_is_table_2(hand) -> None:
    middle = hand.finger("middle")
    assert [row.a for row in middle.dh] == pytest.approx([0.013, 0.018, 0.0175, 0.018], abs=1e-15)
    assert [row.alpha for row in middle.dh] == pytest.approx([math.pi / 2, 0.0, 0.0, 0.0])
    assert all(row.d == 0.0 and row.theta_offset == 0.0 for row in middle.dh)


def test_fingers_joints_and_limits_follow_the_vocabulary(hand) -> None:
    assert tuple(f.name for f in hand.fingers) == FINGER_NAMES
    actuated = [n for f in hand.fingers for n in f.joint_names[:3]]
    assert tuple(actuated) == JOINT_NAMES
    for f in hand.fingers:
        assert f.has_dip == (f.name in FINGERS_WITH_DIP)
        assert len(f.dh) == (4 if f.has_dip else 3)
        assert (f.coupling is None) == (not f.has_dip)
        for lim in f.limits[1:]:
            assert (lim.lower, lim.upper) == pytest.approx((0.0, math.pi / 2))
        assert f.limits[0].upper - f.limits[0].lower == pytest.approx(math.radians(40))
    assert hand.finger("thumb").link_names == ("thumb_knuckle", "thumb_proximal", "thumb_distal")
    assert hand.lower_limits.shape == hand.upper_limits.shape == hand.home.shape == (15,)


def test_rpy_round_trip() -> None:
    for rpy in [(0.1, -0.4, 2.0), (math.pi, 0.0, 0.07), (2.356, 0.0, 0.785)]:
        back = matrix_to_rpy(rpy_to_matrix(rpy))
        assert rpy_to_matrix(back) == pytest.approx(rpy_to_matrix(rpy), abs=1e-12)


def test_explicit_path_loads(tmp_path) -> None:
    path = tmp_path / "hand.yaml"
    path.write_text(SOURCE_YAML.read_text())
    assert load_hand_model(path).source == str(path)


@pytest.mark.parametrize(
    ("edit", "shown"),
    [
        (lambda d: d["fingers"]["middle"]["dh"][1].__setitem__(0, -0.018), "-0.018"),
        (lambda d: d["fingers"]["index"]["limits_deg"][1].__setitem__(1, -5.0), "lower < upper"),
        (lambda d: d["fingers"]["index"]["dh"].pop(), "expected 4 dh rows"),
        (lambda d: d["fingers"]["thumb"].__setitem__("coupling", dict(COUPLING)), "coupling"),
        (lambda d: d["fingers"]["ring"].pop("coupling"), "coupling"),
        (lambda d: d["fingers"]["ring"].__setitem__("coupling", {**COUPLING, "l1": 0.02}), "l1=0.02"),
        (lambda d: d["fingers"]["little"]["dh"][2].__setitem__(1, 10.0), "alpha"),
        (lambda d: d["fingers"].pop("ring"), "missing fingers ['ring']"),
        (lambda d: d["fingers"].__setitem__("sixth", {}), "unknown fingers ['sixth']"),
        (lambda d: d["palm"].__setitem__("mass", -1.0), "-1.0"),
        (lambda d: d["fingers"]["middle"]["links"][0].__setitem__(0, float("nan")), "nan"),
        (lambda d: d.__setitem__("schema_version", 7), "7"),
        (lambda d: d["fingers"]["index"]["mount"].__setitem__("xyz", [0.0, 0.0]), "[0.0, 0.0]"),
        # a coupling whose lambda(90 deg) exceeds the 90 deg DIP limit
        (lambda d: d["fingers"]["index"].__setitem__("coupling", STRONG_COUPLING), "outside the DIP limits"),
    ],
)
def test_invalid_descriptions_are_rejected_with_the_value(edit, shown) -> None:
    data = copy.deepcopy(raw())
    edit(data)
    with pytest.raises(HandModelError, match=None) as info:
        hand_model_from_dict(data, source="test.yaml")
    assert shown in str(info.value)


def test_unreadable_and_malformed_files(tmp_path) -> None:
    with pytest.raises(HandModelError, match="cannot read"):
        load_hand_model(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("palm: [unclosed")
    with pytest.raises(HandModelError, match="invalid YAML"):
        load_hand_model(bad)


@pytest.mark.parametrize(
    ("edit", "key", "reason"),
    [
        (lambda d: d["palm"].__setitem__("mass", 0.0), "palm", "palm mass (kg) must be > 0, got 0.0"),
        (lambda d: d["palm"].__setitem__("mass", -0.25), "palm", "must be > 0, got -0.25"),
        (lambda d: d["palm"]["size"].__setitem__(2, 0.0), "palm", "palm size (m) must be > 0, got 0.0"),
        (
            lambda d: d["fingers"]["ring"]["links"][2].__setitem__(1, 0.0),
            "fingers.ring.links[2]",
            "link ring_intermediate mass (kg) must be > 0, got 0.0",
        ),
        (
            lambda d: d["fingers"]["thumb"]["links"][1].__setitem__(1, -0.009),
            "fingers.thumb.links[1]",
            "thumb_proximal mass (kg) must be > 0, got -0.009",
        ),
        (
            lambda d: d["fingers"]["thumb"]["dh"][2].__setitem__(0, 0.0),
            "fingers.thumb.dh[2]",
            "link length) must be > 0 m, got 0.0",
        ),
        (
            lambda d: d["fingers"]["middle"]["dh"][1].__setitem__(0, -0.018),
            "fingers.middle.dh[1]",
            "must be > 0 m, got -0.018",
        ),
        (
            lambda d: d["fingers"]["index"]["links"][3].__setitem__(0, -0.001),
            "fingers.index.links[3]",
            "index_distal radius (m) must be > 0",
        ),
    ],
)
def test_non_positive_masses_and_lengths_are_refused_with_the_key(edit, key, reason) -> None:
    data = copy.deepcopy(raw())
    edit(data)
    with pytest.raises(HandModelError) as info:
        hand_model_from_dict(data, source="test.yaml")
    message = str(info.value)
    assert message.startswith("test.yaml: ")
    assert f"{key}:" in message and reason in message, message


def test_a_thumb_inside_the_palm_at_rest_is_refused(tmp_path) -> None:
    data = copy.deepcopy(raw())
    # the thumb laid along the palm's palmar face, pointing across it
    data["fingers"]["thumb"]["mount"] = {"xyz": [0.0, 0.040, -0.010], "rpy_deg": [180.0, 0.0, -90.0]}
    with pytest.raises(HandModelError, match=r"fingers\.thumb: the thumb_proximal link intersects the palm"):
        hand_model_from_dict(data, source="test.yaml")
    path = tmp_path / "hand.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(HandModelError, match=r"hand\.yaml: fingers\.thumb: .* intersects the palm at rest by"):
        load_hand_model(path)


def test_a_thumb_through_the_index_finger_at_rest_is_refused() -> None:
    data = copy.deepcopy(raw())
    index = data["fingers"]["index"]["mount"]
    # the thumb mounted on the index finger's knuckle, pointing the same way
    data["fingers"]["thumb"]["mount"] = {"xyz": list(index["xyz"]), "rpy_deg": list(index["rpy_deg"])}
    with pytest.raises(HandModelError, match=r"fingers\.thumb: the thumb_knuckle link intersects index_knuckle"):
        hand_model_from_dict(data, source="test.yaml")


def test_a_hand_model_cannot_be_assembled_around_the_check(hand) -> None:
    """The check runs in HandModel itself, so no caller (the MuJoCo and URDF generators take a
    HandModel) can hold an inconsistent hand, however it was built."""
    import dataclasses

    thumb = hand.finger("thumb")
    sunk = dataclasses.replace(thumb, mount=dataclasses.replace(thumb.mount, xyz=(0.0, 0.0, 0.0)))
    with pytest.raises(HandModelError, match="intersects the palm at rest"):
        dataclasses.replace(hand, fingers=(sunk, *hand.fingers[1:]))
