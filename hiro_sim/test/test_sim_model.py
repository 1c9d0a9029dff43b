"""The generated model: regeneration, compilation, geometry against hiro_kinematics, actuation."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hiro_kinematics.actuator_params import load_actuator_params
from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_kinematics.opposition import OPPOSED_FINGERS, PAD_BACK_FRACTION, opposition
from hiro_msgs_py.joints import FINGER_NAMES, FINGERS_WITH_DIP, JOINT_INDEX, JOINT_NAMES
from hiro_msgs_py.topics import PALM_FRAME
from hiro_sim import model_builder as mb
from hiro_sim.actuation import MOTOR_NAMES, joint_torques, mix_duties
from hiro_sim.coupling_fit import coupling_fit
from hiro_sim.hand_mjcf import (
    FINGERTIP_SITE,
    GLOVE_GROUP,
    HAND_ACTUATION_FILE,
    HAND_BODY_FILE,
    SimPhysics,
    build_hand_xml,
)
from hiro_sim.scene_mjcf import build_scene_xml
from hiro_sim.simulation import load_model, warning_counts
from hiro_sim.tasks import TASKS

HAND = load_hand_model()
ACT = load_actuator_params()
STALL = ACT.joint_stall_torque()
"""(15,) N*m at each joint at duty 1 and rest, from the hand description's actuation section."""


def test_committed_model_files_match_a_fresh_generation() -> None:
    assert mb.stale_files(mb.source_model_dir()) == [], (
        "run `python -m hiro_sim.model_builder` after changing the hand description"
    )


def test_check_mode_reports_stale_files(tmp_path) -> None:
    assert mb.main(["--out", str(tmp_path), "--check"]) == 1
    assert mb.main(["--out", str(tmp_path)]) == 0
    assert mb.main(["--out", str(tmp_path), "--check"]) == 0
    (tmp_path / "scene_cup.xml").write_text("<mujoco/>")
    assert mb.stale_files(tmp_path) == ["scene_cup.xml"]


def _arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {
        name: value
        for name in dir(model)
        if not name.startswith("_") and isinstance(value := getattr(model, name), np.ndarray)
    }


@pytest.mark.parametrize("task", [None, *TASKS])
def test_the_files_include_the_one_hand_and_compile_to_the_inline_model(task: str | None) -> None:
    """hiro_hand.xml and every scene <include> the hand's two fragments instead of writing the
    hand again, and compile to exactly the model of the self-contained (inline) text."""
    if task is None:
        name, inline = "hiro_hand.xml", build_hand_xml(HAND)
    else:
        name, inline = f"scene_{task}.xml", build_scene_xml(task, HAND, include=False)
    text = (mb.source_model_dir() / name).read_text()
    assert f'<include file="{HAND_BODY_FILE}" />' in text
    assert f'<include file="{HAND_ACTUATION_FILE}" />' in text
    assert "_mcp_roll" not in text and "_glove" not in text  # no joint or actuator of the hand
    assert '<key name="home"' in text
    included = _arrays(load_model(name))
    expected = _arrays(mujoco.MjModel.from_xml_string(inline))
    assert included.keys() == expected.keys()
    differing = [k for k in expected if not np.array_equal(included[k], expected[k])]
    assert differing == []


@pytest.mark.parametrize("file_name", ["hiro_hand.xml", *[f"scene_{t}.xml" for t in TASKS]])
def test_every_model_compiles_and_steps_without_warnings(file_name: str) -> None:
    model = load_model(file_name)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    rng = np.random.default_rng(0)
    motors = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in MOTOR_NAMES]
    for _ in range(10):  # 0.5 s of random duties on all motors
        data.ctrl[motors] = rng.uniform(-1, 1, len(motors))
        mujoco.mj_step(model, data, nstep=int(0.05 / model.opt.timestep))
    assert warning_counts(data) == {}
    assert np.all(np.isfinite(data.qpos))


def _qpos_for(model: mujoco.MjModel, q15: np.ndarray, dip: str) -> np.ndarray:
    qpos = np.zeros(model.nq)
    for name, value in zip(JOINT_NAMES, q15, strict=True):
        qpos[model.joint(name).qposadr[0]] = value
    for finger in HAND.fingers:
        if finger.coupling is None:
            continue
        pip = q15[JOINT_INDEX[f"{finger.name}_pip"]]
        if dip == "exact":
            value = coupling_angle(finger.coupling, np.array([pip]))[0]
        else:  # what the model's equality constraint enforces
            coefs = model.eq(f"{finger.name}_coupling").data[:5]
            value = np.polynomial.polynomial.polyval(pip, coefs)
        qpos[model.joint(f"{finger.name}_dip").qposadr[0]] = value
    return qpos


def _random_configs(n: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(HAND.lower_limits, HAND.upper_limits, size=(n, 15))


@pytest.mark.parametrize("dip, tol_m", [("exact", 1e-9), ("polynomial", 0.5e-3)])
def test_fingertips_match_hiro_kinematics_fk(dip: str, tol_m: float) -> None:
    """MuJoCo fingertip sites vs hiro_kinematics.fk in the palm frame, 200 random poses."""
    model = load_model("hiro_hand.xml")
    data = mujoco.MjData(model)
    tips = [model.site(FINGERTIP_SITE.format(finger=f)).id for f in FINGER_NAMES]
    configs = _random_configs(200)
    expected = fingertip_positions(HAND, configs)
    worst = 0.0
    for q, want in zip(configs, expected, strict=True):
        data.qpos[:] = _qpos_for(model, q, dip)
        mujoco.mj_kinematics(model, data)
        worst = max(worst, float(np.abs(data.site_xpos[tips] - want).max()))
    assert worst < tol_m, f"worst fingertip error {worst * 1e3:.4f} mm ({dip} DIP)"


def test_scene_palm_frame_fingertips_match_fk_on_the_rail() -> None:
    """In a scene (palm mounted on the rail, rotated), the palm-frame tips still match FK."""
    from hiro_sim.simulation import Simulation

    sim = Simulation("cup", 1)
    q = _random_configs(1, seed=3)[0]
    full = _qpos_for(load_model("hiro_hand.xml"), q, "exact")
    hand_model = load_model("hiro_hand.xml")
    for name in (*JOINT_NAMES, *[f"{f}_dip" for f in FINGERS_WITH_DIP]):
        sim.data.qpos[sim.model.joint(name).qposadr[0]] = full[hand_model.joint(name).qposadr[0]]
    mujoco.mj_kinematics(sim.model, sim.data)
    np.testing.assert_allclose(sim.fingertips_palm(), fingertip_positions(HAND, q), atol=1e-9)


def test_coupling_polynomial_error_is_small_and_measured() -> None:
    for finger in HAND.fingers:
        if finger.coupling is None:
            continue
        pip = finger.limits[2]
        fit = coupling_fit(finger.coupling, pip.lower, pip.upper)
        assert fit.coefs[0] == 0.0  # lambda(0) = 0 exactly
        assert fit.max_error_rad < math.radians(0.2), fit.max_error_rad
        grid = np.linspace(pip.lower, pip.upper, 50)
        err = np.polynomial.polynomial.polyval(grid, fit.coefs) - coupling_angle(finger.coupling, grid)
        assert np.abs(err).max() <= fit.max_error_rad + 1e-12


def test_physics_keeps_dip_on_the_coupling_under_motion() -> None:
    """Driving the PIPs, the equality constraint keeps DIP within 1 deg of lambda(PIP).

    Contacts are off: curling together, the opposable thumb's distal phalanx meets the index
    finger's and pushes its DIP (the contact test is test_the_thumb_pad_reaches_...)."""
    model = load_model("hiro_hand.xml")
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(model)
    data.ctrl[[model.actuator(f"{f}_pip_motor").id for f in FINGER_NAMES]] = 0.6
    worst = 0.0
    for _ in range(100):
        mujoco.mj_step(model, data, nstep=5)
        for finger in HAND.fingers:
            if finger.coupling is None:
                continue
            pip = data.qpos[model.joint(f"{finger.name}_pip").qposadr[0]]
            dip = data.qpos[model.joint(f"{finger.name}_dip").qposadr[0]]
            lam = coupling_angle(finger.coupling, np.array([np.clip(pip, 0, None)]))[0]
            worst = max(worst, abs(dip - lam))
    assert worst < math.radians(1.0), math.degrees(worst)


def test_mixing_is_common_pull_and_difference() -> None:
    u = np.zeros(15)
    u[JOINT_INDEX["index_mcp_pitch"]] = 0.4
    u[JOINT_INDEX["index_mcp_roll"]] = 0.1
    u[JOINT_INDEX["thumb_pip"]] = -0.7
    m = mix_duties(u)
    left, right = MOTOR_NAMES.index("index_mcp_left_motor"), MOTOR_NAMES.index("index_mcp_right_motor")
    assert m[left] == pytest.approx(0.5) and m[right] == pytest.approx(0.3)
    assert m[MOTOR_NAMES.index("thumb_pip_motor")] == pytest.approx(-0.7)
    np.testing.assert_allclose(joint_torques(m), u * STALL, atol=1e-12)
    # saturation: the shared motors clip together
    sat = mix_duties(np.tile([0.6, 0.8, 0.0], 5))
    assert sat.max() == 1.0


def test_mujoco_joint_torques_equal_duty_times_stall_torque() -> None:
    model = load_model("hiro_hand.xml")
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    u = rng.uniform(-0.45, 0.45, 15)  # unsaturated: |pitch| + |roll| < 1
    data.ctrl[[model.actuator(n).id for n in MOTOR_NAMES]] = mix_duties(u)
    mujoco.mj_forward(model, data)
    dofs = [model.joint(n).dofadr[0] for n in JOINT_NAMES]
    np.testing.assert_allclose(data.qfrc_actuator[dofs], u * STALL, atol=1e-9)
    # the torque-speed line: moving at a joint's no-load speed, full duty gives no torque
    pip = JOINT_INDEX["middle_pip"]
    data.ctrl[:] = 0.0
    data.ctrl[model.actuator("middle_pip_motor").id] = 1.0
    data.qvel[:] = 0.0
    data.qvel[model.joint("middle_pip").dofadr[0]] = ACT.joint_no_load_speed()[pip]
    mujoco.mj_forward(model, data)
    assert data.actuator_force[model.actuator("middle_pip_motor").id] == pytest.approx(0.0, abs=1e-6)
    data.qvel[model.joint("middle_pip").dofadr[0]] = 0.5 * ACT.joint_no_load_speed()[pip]
    mujoco.mj_forward(model, data)
    assert data.qfrc_actuator[model.joint("middle_pip").dofadr[0]] == pytest.approx(0.5 * STALL[pip], rel=1e-6)


def test_glove_group_is_disabled_by_default() -> None:
    model = load_model("scene_cup.xml")
    assert model.opt.disableactuator & (1 << GLOVE_GROUP)


def test_motor_constants_come_from_the_emulator_plant() -> None:
    from hiro_driver.plant import PlantParams

    p = PlantParams()
    phys = SimPhysics()
    # one source: the plant's no-load speed and spring are the MuJoCo motors' line and springs
    k = {"mcp_roll": ACT.transmission.ratio("mcp_roll"), "mcp_pitch": ACT.transmission.ratio("mcp_pitch")}
    k["pip"] = ACT.transmission.ratio("pip")
    assert phys.motor_damping == pytest.approx(ACT.motor.stall_torque / ACT.motor.no_load_speed)
    assert phys.motor_armature / phys.motor_damping == pytest.approx(p.tau_m)
    np.testing.assert_allclose(p.v_max, ACT.motor.no_load_speed / np.tile([k["mcp_roll"], k["mcp_pitch"], k["pip"]], 5))
    np.testing.assert_allclose(np.asarray(p.k_spring) * STALL, phys.spring_stiffness)
    assert p.deadband == ACT.motor.deadband
    model = load_model("hiro_hand.xml")
    assert model.jnt_stiffness[model.joint("index_pip").id] == pytest.approx(phys.spring_stiffness)
    motor = model.actuator("index_pip_motor")
    assert motor.gainprm[0] == pytest.approx(ACT.motor.stall_torque)
    assert motor.biasprm[2] == pytest.approx(-phys.motor_damping)
    assert model.tendon_armature[model.tendon("index_pip_wire").id] == pytest.approx(phys.motor_armature)


def _hand_geoms(model: mujoco.MjModel) -> set[int]:
    """The geoms of the palm body and of every body below it."""
    palm = model.body(PALM_FRAME).id

    def in_hand(body: int) -> bool:
        while body > 0 and body != palm:
            body = int(model.body_parentid[body])
        return body == palm

    return {g for g in range(model.ngeom) if in_hand(int(model.geom_bodyid[g]))}


def test_the_open_hand_has_no_self_contact() -> None:
    """At the home keyframe (every joint 0) no two geoms of the hand touch, in the hand model
    and in every scene (where the palm rides the rail)."""
    for name in ("hiro_hand.xml", *[f"scene_{t}.xml" for t in TASKS]):
        model = load_model(name)
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
        mujoco.mj_forward(model, data)
        hand = _hand_geoms(model)
        touching = [
            (model.geom(c.geom1).name, model.geom(c.geom2).name, c.dist)
            for c in data.contact[: data.ncon]
            if c.geom1 in hand and c.geom2 in hand
        ]
        assert touching == [], f"{name}: {touching}"


@pytest.mark.parametrize("finger", OPPOSED_FINGERS)
def test_the_thumb_pad_reaches_the_finger_pad_in_mujoco(finger: str) -> None:
    """The kinematic contact of hiro_kinematics.opposition, posed in MuJoCo: the pads (from
    the fingertip sites) meet within 1 mm and MuJoCo's distal capsules touch."""
    found = opposition(HAND, finger)
    q = np.zeros(15)
    q[0:3] = found.thumb_q
    k = FINGER_NAMES.index(finger)
    q[3 * k : 3 * k + 3] = found.finger_q
    model = load_model("hiro_hand.xml")
    data = mujoco.MjData(model)
    thumb_geom, finger_geom = model.geom("thumb_distal_geom").id, model.geom(f"{finger}_distal_geom").id
    data.qpos[:] = _qpos_for(model, q, "exact")
    mujoco.mj_forward(model, data)
    # the pads from MuJoCo's own kinematics of the generated model
    pad_points = []
    for name in ("thumb", finger):
        f = HAND.finger(name)
        tip = model.site(FINGERTIP_SITE.format(finger=name)).id
        rot = data.site_xmat[tip].reshape(3, 3)
        pad_points.append(
            data.site_xpos[tip] - PAD_BACK_FRACTION * f.dh[-1].a * rot[:, 0] + f.links[-1].radius * rot[:, 1]
        )
    assert np.linalg.norm(pad_points[0] - pad_points[1]) <= 1e-3
    fromto = np.zeros(6)
    gap = mujoco.mj_geomDistance(model, data, thumb_geom, finger_geom, 0.05, fromto)
    assert gap <= 1e-3, f"posed: distal capsules {gap * 1e3:.2f} mm apart"
    if gap <= 0.0:
        pair = {thumb_geom, finger_geom}
        assert any({c.geom1, c.geom2} == pair for c in data.contact[: data.ncon])
