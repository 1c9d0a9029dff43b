"""The egg-crate foam of foam_grasp: its profile (objects.EggCrate), the generated model's
geoms against that one source of its sizes, its contacts, and the wearer's hook lifting it."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES
from hiro_sim.errors import TaskError
from hiro_sim.hand_mjcf import SimPhysics
from hiro_sim.objects import Box
from hiro_sim.rail_profile import make_rail_profile
from hiro_sim.rig_setup import TABLE_TOP_Z
from hiro_sim.scene_layout import PALM_MOUNT_ROT, SceneLayout, grasp_point
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation, load_model
from hiro_sim.tasks import TASKS
from hiro_sim.tasks.foam_grasp import FOAM, FOAM_CRATE
from hiro_sim.tasks.foam_rotate import FOAM_ROTATE
from hiro_sim.tasks.hook import HOOK_CURL_S, HOOK_DWELL_S, HOOK_SYNERGY
from hiro_sim.wearer import VirtualWearer, run_episode


def test_egg_crate_profile_counts_and_cut_edges() -> None:
    crate = FOAM_CRATE
    assert crate.thickness == pytest.approx(crate.base + crate.bump_height)
    centres = crate.bump_centres()
    assert len(centres) == crate.columns * crate.rows
    xs = sorted({x for x, _, _, _ in centres})
    zs = sorted({z for _, z, _, _ in centres})
    # peaks on the far (-x) end and where the lip begins, on the bottom and top edges
    assert xs[0] == pytest.approx(-crate.length / 2)
    assert xs[-1] == pytest.approx(crate.length / 2 - crate.lip)
    assert zs[0] == pytest.approx(-crate.height / 2) and zs[-1] == pytest.approx(crate.height / 2)
    assert np.allclose(np.diff(xs), crate.pitch) and np.allclose(np.diff(zs), crate.pitch)
    for x, z, cut_x, cut_z in centres:  # a bump on an edge keeps only its inner half
        assert cut_x == (1 if x == xs[0] else -1 if x == xs[-1] else 0)
        assert cut_z == (1 if z == zs[0] else -1 if z == zs[-1] else 0)


@pytest.mark.parametrize(
    "bad",
    [dict(pitch=0.0), dict(height=0.070), dict(lip=0.020), dict(lip=-0.001), dict(base=math.nan), dict(lip=0.035)],
)
def test_egg_crate_rejects_bad_sizes(bad: dict) -> None:
    with pytest.raises(TaskError, match="egg-crate"):
        dataclasses.replace(FOAM_CRATE, **bad)


def _body_frame_extent(model: mujoco.MjModel, data: mujoco.MjData, geom: int, body: int) -> np.ndarray:
    """``(2, 3)`` min / max of a geom's points in its body's frame (box corners, mesh vertices)."""
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        a, n = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        local = model.mesh_vert[a : a + n]
    else:
        half = model.geom_size[geom]
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    world = data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T
    rot = data.xmat[body].reshape(3, 3)
    in_body = (world - data.xpos[body]) @ rot
    return np.stack([in_body.min(axis=0), in_body.max(axis=0)])


def test_model_foam_geoms_match_the_spec() -> None:
    """The generated scene's foam: a base box and one mesh bump per grid point, filling exactly
    the piece's envelope (length x thickness x height), with the spec's mass."""
    model = load_model("scene_foam_grasp.xml")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    crate = FOAM_CRATE
    assert FOAM.geometry is FOAM_CRATE
    body = model.body("foam").id
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
    names = [model.geom(g).name for g in geoms]
    base = model.geom("foam_geom").id
    assert model.geom_type[base] == mujoco.mjtGeom.mjGEOM_BOX
    assert np.allclose(model.geom_size[base], (crate.length / 2, crate.base / 2, crate.height / 2))
    bumps = [g for g, n in zip(geoms, names, strict=True) if n.startswith("foam_bump")]
    assert len(bumps) == len(crate.bump_centres()) == len(geoms) - 1
    assert all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in bumps)
    ext = np.array([_body_frame_extent(model, data, g, body) for g in geoms])
    lo, hi = ext[:, 0].min(axis=0), ext[:, 1].max(axis=0)
    assert np.allclose(lo, (-crate.length / 2, -crate.base / 2, -crate.height / 2), atol=1e-6)
    assert np.allclose(hi, (crate.length / 2, crate.base / 2 + crate.bump_height, crate.height / 2), atol=1e-6)
    for g, (x, z, _, _) in zip(bumps, crate.bump_centres(), strict=True):
        (bx0, _, bz0), (bx1, by1, bz1) = _body_frame_extent(model, data, g, body)
        assert bx0 >= x - crate.pitch / 2 - 1e-6 and bx1 <= x + crate.pitch / 2 + 1e-6
        assert bz0 >= z - crate.pitch / 2 - 1e-6 and bz1 <= z + crate.pitch / 2 + 1e-6
        assert by1 == pytest.approx(crate.base / 2 + crate.bump_height, abs=1e-6)
    # the lip: no bump reaches into the last `lip` metres of the hooked (+x) end
    assert max(_body_frame_extent(model, data, g, body)[1, 0] for g in bumps) == pytest.approx(
        crate.length / 2 - crate.lip, abs=1e-6
    )
    assert model.body_mass[body] == pytest.approx(FOAM.mass, rel=1e-6)
    # resting on the table, the hooked end where offset_xy puts it
    layout = SceneLayout.for_task(load_hand_model(), TASKS["foam_grasp"])
    grasp = PALM_MOUNT_ROT @ grasp_point(load_hand_model(), crate.base / 2)
    end = data.xpos[body] + data.xmat[body].reshape(3, 3) @ (crate.length / 2, 0, 0)
    assert np.allclose(end[:2], grasp[:2] + np.asarray(FOAM.offset_xy), atol=1e-9)
    assert data.xpos[body][2] == pytest.approx(layout.object_pos[2])
    assert lo[2] + data.xpos[body][2] == pytest.approx(TABLE_TOP_Z, abs=1e-9)


def test_foam_friction_pairs_cover_every_foam_and_finger_geom() -> None:
    model = load_model("scene_foam_grasp.xml")
    foam = {g for g in range(model.ngeom) if model.geom_bodyid[g] == model.body("foam").id}
    fingers = {g for g in range(model.ngeom) if model.geom(g).name.split("_")[0] in FINGER_NAMES}
    pairs = {frozenset((int(a), int(b))) for a, b in zip(model.pair_geom1, model.pair_geom2, strict=True)}
    assert len(pairs) == model.npair
    assert pairs == {frozenset((f, h)) for f in foam for h in fingers}
    assert np.allclose(model.pair_solref, FOAM.solref)
    assert np.allclose(model.pair_solreffriction, FOAM.solref_friction)
    assert np.allclose(model.pair_friction[:, :2], max(FOAM.friction, SimPhysics().finger_friction))
    for other in ("cup", "wire_ball", "foam_rotate", "faucet"):
        assert load_model(f"scene_{other}.xml").npair == 0


def test_foam_rotate_keeps_its_own_block() -> None:
    """foam_rotate's object is still the 80 x 50 x 50 mm, 30 g soft foam block it succeeded
    with, not the grasp task's egg-crate."""
    assert (FOAM_ROTATE.geometry, FOAM_ROTATE.mass, FOAM_ROTATE.material) == (Box(0.040, 0.025, 0.025), 0.030, "foam")
    assert FOAM_ROTATE.solref == (0.02, 1.0) and FOAM_ROTATE.geometry != FOAM.geometry
    model = load_model("scene_foam_rotate.xml")
    assert np.allclose(model.geom_size[model.geom("foam_geom").id], (0.040, 0.025, 0.025))


def test_foam_is_a_hook_task_timed_like_the_mug() -> None:
    """One source for the hook figures: the foam curls in HOOK_CURL_S at constant speed and
    dwells HOOK_DWELL_S, like the cup and the wire ball."""
    hooks = {name for name, spec in TASKS.items() if spec.hook}
    assert hooks == {"foam_grasp", "cup", "wire_ball"}
    for task in hooks:
        assert TASKS[task].close_s == HOOK_CURL_S
        assert TASKS[task].timing.dwell_s == HOOK_DWELL_S
        # the same hook of the four fingers; the thumb's pose is the task's (the wire ball's differs)
        np.testing.assert_array_equal(TASKS[task].synergy.close[3:], HOOK_SYNERGY.close[3:])
        np.testing.assert_array_equal(TASKS[task].synergy.open, HOOK_SYNERGY.open)
        assert TASKS[task].synergy.close[1] > 0 and TASKS[task].synergy.close[2] > 0  # the thumb opposes
    w = VirtualWearer("foam_grasp", None)
    t = np.linspace(w.close_start + 0.5, w.close_start + w.close_s - 0.5, 20)
    pip = np.array([w.planned_targets(float(x))[8] for x in t])  # middle PIP
    assert np.allclose(np.diff(pip), np.diff(pip)[0])  # constant speed
    assert make_rail_profile("foam_grasp", None).grasp_height == TASKS["foam_grasp"].timing.grasp_gap_m


@pytest.mark.parametrize("seed", [2, 3])
def test_wearer_hooks_and_lifts_the_foam(seed: int) -> None:
    """How a lifted piece is held (the rate over seeds 1-40 is test_wearer_episode's): the
    wearer's hook lifts it by the task's own detector (> 20 mm, held 2 s), and at the end of the
    hold it hangs in the fingers: off the table, upright, its lip still hooked."""
    runner = HandSimRunner(Simulation("foam_grasp", seed=seed))
    runner.reset("foam_grasp", seed)
    result = run_episode(runner, VirtualWearer("foam_grasp", seed))
    assert result.success, result.detail
    assert "held 0.00" not in result.detail  # still held when the episode ends
    m, d = runner.sim.model, runner.sim.data
    body = m.body("foam").id
    touching = {(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[: d.ncon]}
    assert not any("table" in a + b and "foam" in a + b for a, b in touching), touching
    hooked = {
        n.split("_")[0] for a, b in touching if "foam" in a + b for n in (a, b) if n.split("_")[0] in FINGER_NAMES
    }
    assert len(hooked) >= 3, touching
    tilt = math.degrees(math.acos(min(1.0, d.xmat[body].reshape(3, 3)[2, 2])))
    assert tilt < 10.0
