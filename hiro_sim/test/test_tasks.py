"""The task registry (hiro_sim.tasks): one module per task, and what the rest reads from it."""

from __future__ import annotations

import importlib
import pkgutil

import mujoco
import numpy as np
import pytest

from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.tasks import BC_TASKS, PAPER_BC_SUCCESS
from hiro_sim import tasks as registry
from hiro_sim.errors import TaskError
from hiro_sim.scene_layout import SceneLayout
from hiro_sim.simulation import load_model
from hiro_sim.tasks import TASKS, TaskSpec, task_spec

HAND = load_hand_model()


def test_one_module_per_task_and_the_bc_tasks_first() -> None:
    modules = {m.name for m in pkgutil.iter_modules(registry.__path__)} - {"spec", "hook"}
    assert modules == set(TASKS)
    for name in modules:
        spec = importlib.import_module(f"hiro_sim.tasks.{name}").TASK
        assert isinstance(spec, TaskSpec) and spec.name == name and TASKS[name] is spec
    assert tuple(TASKS)[: len(BC_TASKS)] == BC_TASKS
    assert set(PAPER_BC_SUCCESS) <= set(TASKS)


def test_unknown_task_is_a_task_error_listing_the_known_ones() -> None:
    with pytest.raises(TaskError, match="known tasks:.*cup"):
        task_spec("juggling")


def test_every_task_has_a_description_and_a_fresh_detector_each_time() -> None:
    for spec in TASKS.values():
        assert spec.description
        assert spec.detector() is not spec.detector()


@pytest.mark.parametrize("task", list(TASKS))
def test_the_layout_tracks_the_body_the_scene_names_after_the_object(task: str) -> None:
    """``SceneLayout.tracked_pos`` (what the wearer node compares task/object_pose with) is
    where the compiled scene puts the object's body at its home keyframe."""
    spec = task_spec(task)
    layout = SceneLayout.for_task(HAND, spec)
    model = load_model(f"scene_{task}.xml")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    body = model.body(spec.obj.name).id
    np.testing.assert_allclose(data.xpos[body], layout.tracked_pos, atol=1e-7)
    assert spec.obj.geometry.hinged == (
        model.body_jntnum[body] == 1 and model.jnt_type[model.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_HINGE
    )
