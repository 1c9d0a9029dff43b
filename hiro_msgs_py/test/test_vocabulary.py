"""The shared vocabulary: joint order, names, QoS specs, pure reordering."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hiro_msgs_py import joint_order, joints, qos, tasks, topics
from hiro_msgs_py.errors import JointNameError, JointValueError


def test_fifteen_joints_finger_major():
    assert joints.NUM_JOINTS == 15
    assert joints.JOINT_NAMES[:3] == ("thumb_mcp_roll", "thumb_mcp_pitch", "thumb_pip")
    assert joints.JOINT_NAMES[-1] == "little_pip"
    assert len(set(joints.JOINT_NAMES)) == 15
    assert joints.finger_joint_indices("middle") == (6, 7, 8)
    assert joints.JOINT_NAMES[joints.JOINT_INDEX["ring_mcp_pitch"]] == "ring_mcp_pitch"


def test_thumb_has_no_dip_and_dips_are_not_actuated():
    assert "thumb_dip" not in joints.DIP_JOINT_NAMES
    assert len(joints.DIP_JOINT_NAMES) == 4
    assert not set(joints.DIP_JOINT_NAMES) & set(joints.JOINT_NAMES)


def test_step_is_one_degree():
    assert joints.JOINT_STEP_RAD == pytest.approx(math.pi / 180)


def test_joint_name_rejects_unknowns():
    assert joints.joint_name("index", "pip") == "index_pip"
    with pytest.raises(ValueError, match="unknown finger"):
        joints.joint_name("pinky", "pip")
    with pytest.raises(ValueError, match="unknown joint type"):
        joints.joint_name("index", "dip")


def test_topic_names_are_relative_except_global_ones():
    names = {k: v for k, v in vars(topics).items() if k.isupper() and isinstance(v, str)}
    absolute = {k for k, v in names.items() if v.startswith("/")}
    assert absolute == {"DIAGNOSTICS", "CLOCK"}


def test_qos_specs_validate():
    assert qos.IMAGE_QOS.reliability == "best_effort"
    assert qos.LATCHED_QOS.durability == "transient_local"
    with pytest.raises(ValueError, match="depth"):
        qos.QosSpec(depth=0, reliability="reliable", durability="volatile")


def test_paper_success_rates_mean():
    assert set(tasks.PAPER_BC_SUCCESS) == set(tasks.BC_TASKS)
    # The paper states a mean of 0.722, but its five rates average 0.754: both are kept.
    assert np.mean(list(tasks.PAPER_BC_SUCCESS.values())) == pytest.approx(0.754, abs=1e-3)
    assert tasks.PAPER_BC_MEAN_REPORTED == 0.722


@given(st.permutations(list(joints.JOINT_NAMES)))
def test_reorder_any_permutation(perm):
    values = [float(joints.JOINT_INDEX[n]) for n in perm]
    out, present = joint_order.to_canonical(perm, values)
    np.testing.assert_array_equal(out, np.arange(15.0))
    assert present.all()


def test_subset_only_when_allowed():
    names = ["index_pip", "thumb_mcp_roll"]
    with pytest.raises(JointNameError, match="missing joint names"):
        joint_order.to_canonical(names, [1.0, 2.0])
    out, present = joint_order.to_canonical(names, [1.0, 2.0], allow_subset=True)
    assert out[joints.JOINT_INDEX["index_pip"]] == 1.0 and out[0] == 2.0
    assert present.sum() == 2 and np.isnan(out[present == 0]).all()


@pytest.mark.parametrize(
    ("names", "values", "error", "match"),
    [
        (["index_pip", "index_pip"], [1.0, 2.0], JointNameError, "duplicated.*index_pip"),
        (["index_dip"], [1.0], JointNameError, "unknown joint names.*index_dip"),
        (["index_pip"], [1.0, 2.0], JointValueError, "2 values for 1 joint names"),
    ],
)
def test_bad_names_and_lengths(names, values, error, match):
    with pytest.raises(error, match=match):
        joint_order.to_canonical(names, values, allow_subset=True)


def test_require_finite_names_the_joint():
    v = np.zeros(15)
    v[4] = np.nan
    with pytest.raises(JointValueError, match="index_mcp_pitch"):
        joint_order.require_finite(v)
    with pytest.raises(JointValueError, match="shape"):
        joint_order.require_shape(np.zeros(14))


def test_pure_modules_import_without_rclpy():
    code = (
        "import sys; import hiro_msgs_py.joints, hiro_msgs_py.topics, hiro_msgs_py.qos, "
        "hiro_msgs_py.joint_order, hiro_msgs_py.image_codec, hiro_msgs_py.tasks; "
        "assert 'rclpy' not in sys.modules, 'rclpy imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
