"""The plant: masses, the seated keyframe on the seat, the closed loop of the weld, the
human's trunk and its servo, where the ground pushes on the feet."""

import mujoco
import numpy as np
import pytest
from omegaconf import OmegaConf

from sts_repro.controllers import build_controller
from sts_repro.evaluation.rollout import simulate
from sts_repro.ground import rollout_centre_of_pressure
from sts_repro.joints import ACTUATED_JOINTS
from sts_repro.model import PlantConfigError, exoskeleton_mass_kg, human_segments
from sts_repro.reference.trajectory import Reference
from sts_repro.task import ClosedLoop, SitToStand, SitToStandPhysics

from .conftest import JointPD, constant_reference, controller_config

SEAT_SHARE_OF_WEIGHT = 0.718
"""Mean seat normal force over m g, the PID benchmark holding the seated angles for 1 s
(measured on the default plant; sts_repro/model/README.md states it)."""


def test_masses(physics, plant_cfg):
    # The builder scales the human to the configured total; the exoskeleton is Table 1's
    # links, 3.5835 kg (the paper's "3.58 kg").
    assert physics.model.body_mass.sum() == pytest.approx(75.0, rel=1e-12)
    assert exoskeleton_mass_kg(plant_cfg) == pytest.approx(3.5835, rel=1e-12)
    exo_bodies = {
        physics.model.id2name(i, "body"): physics.model.body_mass[i]
        for i in range(physics.model.nbody)
        if (physics.model.id2name(i, "body") or "").startswith("exo_")
    }
    assert sum(exo_bodies.values()) == pytest.approx(3.5835, rel=1e-12)
    for name, link in plant_cfg.exoskeleton.items():
        bodies = [f"exo_{name}"] if not link.bilateral else [f"exo_{name}_l", f"exo_{name}_r"]
        for body in bodies:
            assert exo_bodies[body] == pytest.approx(link.mass_kg), body


def test_joints_and_actuators(physics, plant_cfg):
    model = physics.model
    for name in ACTUATED_JOINTS:
        model.name2id(name, "joint")
        actuator = model.name2id(name, "actuator")
        joint_type = name.split("_")[0]
        limit = plant_cfg.torque_limit_nm[joint_type]
        assert tuple(model.actuator_ctrlrange[actuator]) == (-limit, limit)
    for side in ("l", "r"):
        joint = model.name2id(f"hip_rotation_{side}", "joint")
        assert model.jnt_stiffness[joint] > 0  # passive, not actuated
    # Six exoskeleton actuators, then the human's servos: lumbar, shoulders, elbows.
    assert model.nu == 11
    assert model.id2name(physics.trunk_actuator_index, "actuator") == "lumbar_servo"
    for joint, actuator in zip(
        ("lumbar", "shoulder_r", "shoulder_l", "elbow_r", "elbow_l"),
        physics.human_actuator_index,
        strict=True,
    ):
        assert model.id2name(actuator, "actuator") == f"{joint}_servo"
        assert model.actuator_trnid[actuator, 0] == model.name2id(joint, "joint")
        assert not model.actuator_ctrllimited[actuator]
    assert model.opt.timestep == pytest.approx(0.001)
    model.name2id("side", "camera")
    for key in ("seated", "standing"):
        model.name2id(key, "key")


def test_seated_hold(physics, plant_cfg):
    """Held at the seated angles for 2 s, the body rests on the seat and stays put."""
    physics.reset_to_keyframe("seated")
    q_seated = physics.joint_angles()[0].copy()
    seated = plant_cfg.postures_deg.seated
    np.testing.assert_allclose(np.rad2deg(q_seated), [seated.hip, seated.knee, seated.ankle])
    assert np.rad2deg(physics.trunk_angle()) == pytest.approx(seated.trunk)
    com0 = physics.center_of_mass()
    reference = constant_reference(q_seated, 2.0, trunk_rad=physics.trunk_angle())
    loop = ClosedLoop(physics, JointPD(), reference)
    physics.closed_loop = loop
    physics.step(loop.n_ticks)
    assert not loop.diverged
    weight = physics.model.body_mass.sum() * 9.81
    # Measured: the seat carries 72.3 % of body weight, the COM moves 0.9 mm.
    assert 0.67 * weight < physics.seat_force_n() < 0.77 * weight
    assert np.linalg.norm(physics.center_of_mass() - com0) < 0.0015
    assert all(w.number == 0 for w in physics.data.warning)


def test_seat_share_of_body_weight(physics):
    """Held at the seated angles by the PID benchmark, the seat carries 60% of body weight.

    The body rests on the seat and both feet, a statically indeterminate support, so the
    share is the holding controller's: this is the one the model README states.
    """
    physics.reset_to_keyframe("seated")
    controller = build_controller(controller_config("pid"), physics)
    reference = constant_reference(physics.joint_angles()[0], 1.0, trunk_rad=physics.trunk_angle())
    loop = ClosedLoop(physics, controller, reference)
    physics.closed_loop = loop
    seat_force_n = []
    while not loop.done:
        physics.step(1)
        seat_force_n.append(physics.seat_force_n())
    assert not loop.diverged
    weight_n = physics.model.body_mass.sum() * -physics.model.opt.gravity[2]
    share = np.mean(seat_force_n) / weight_n
    assert share == pytest.approx(SEAT_SHARE_OF_WEIGHT, abs=0.02)


def test_weld_holds_the_second_foot(physics):
    """Leaning the trunk forward on the seat and back keeps the right foot within 0.25 mm
    (measured: 0.15 mm)."""
    physics.reset_to_keyframe("seated")
    n = 1501
    t = np.arange(n) * 0.001
    start = physics.joint_angles()[0].copy()
    end = start + np.deg2rad([20, -5, 5])
    s = 0.5 - 0.5 * np.cos(2 * np.pi * t / t[-1])
    q = start + (end - start) * s[:, None]
    trunk = np.full(n, physics.trunk_angle())
    ref = Reference(
        t,
        q,
        np.gradient(q, t, axis=0),
        np.zeros((n, 3)),
        np.zeros(n, dtype=int),
        trunk,
        np.zeros(n),
        np.zeros(n),
    )
    loop = ClosedLoop(physics, JointPD(), ref)
    physics.closed_loop = loop
    worst = 0.0
    while not loop.done:
        physics.step(50)
        worst = max(worst, physics.weld_slip_m())
    assert not loop.diverged
    assert worst < 2.5e-4


def test_closed_loop_dynamics_match_inverse_dynamics(physics):
    """The symmetric closed-loop model equals mj_inverse with the weld active (no seat)."""
    physics.set_posture(np.deg2rad([40, 30, 10]), np.deg2rad(15))
    accel = np.array([1.0, -2.0, 0.5])
    physics.data.qvel[physics.dof_index] = np.array([0.3, -0.4, 0.1])
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    mass, bias = physics.closed_loop_dynamics()
    tau_model = mass @ accel + bias
    # Inverse dynamics of the tree for the same motion; the weld does no work along it,
    # so the work-equivalent per-side torque is half the sum over both legs.
    physics.data.qacc[:] = 0.0
    physics.data.qacc[physics.dof_index] = accel[None, :]
    mujoco.mj_inverse(physics.model.ptr, physics.data.ptr)
    tree = physics.data.qfrc_inverse.copy()
    # mj_inverse's qfrc_inverse includes the (here almost zero) weld constraint force.
    generalized = physics.data.qfrc_inverse + physics.data.qfrc_constraint
    symmetric = 0.5 * (generalized[physics.dof_index[0]] + generalized[physics.dof_index[1]])
    np.testing.assert_allclose(tau_model, symmetric, rtol=1e-6, atol=1e-6)
    assert np.abs(tree).max() > 1.0  # a real check, not all zeros


def test_bad_plant_config(plant_cfg):
    seated = plant_cfg.postures_deg.seated
    cfg = OmegaConf.merge(plant_cfg, {"torque_limit_nm": {"knee": -5.0}})
    with pytest.raises(PlantConfigError, match="torque_limit_nm.knee"):
        SitToStandPhysics.from_config(cfg, seated)
    cfg = OmegaConf.merge(plant_cfg, {"physics": {"timestep_s": 0.0}})
    with pytest.raises(PlantConfigError, match="timestep_s"):
        SitToStandPhysics.from_config(cfg, seated)
    cfg = OmegaConf.merge(plant_cfg, {"trunk_servo": {"stiffness_nm_per_rad": -1.0}})
    with pytest.raises(PlantConfigError, match="trunk_servo.stiffness_nm_per_rad"):
        SitToStandPhysics.from_config(cfg, seated)
    with pytest.raises(PlantConfigError, match="missing 'trunk'"):
        SitToStandPhysics.from_config(plant_cfg, {"hip": 60.0, "knee": 90.0, "ankle": 20.0})


def test_locking_the_lumbar_joint_and_the_arms_gives_winters_hat_back(physics, plant_cfg):
    """Pelvis, upper body and the two arms hanging along it, as built in the plant, have
    the HAT's mass, centre of mass and inertia (about the sagittal axis, through its
    centre of mass); the arms are Winter's upper arm, forearm and hand."""
    human_kg = plant_cfg.subject.mass_kg - exoskeleton_mass_kg(plant_cfg)
    seg = human_segments(plant_cfg.segments, human_kg, plant_cfg.subject.height_m)
    hat = seg["hat"]
    model, data = physics.model.ptr, mujoco.MjData(physics.model.ptr)
    mujoco.mj_forward(model, data)  # qpos0: standing, arms hanging
    hip_z = data.xpos[model.body("hip_yoke_l").id, 2]
    bodies = ["pelvis", "trunk"] + [f"{p}_{s}" for p in ("upper_arm", "forearm") for s in "lr"]
    ids = [model.body(name).id for name in bodies]
    mass = model.body_mass[ids]
    com = data.xipos[ids]
    assert mass.sum() == pytest.approx(hat.mass_kg)
    arm_kg = (0.028 + 0.016 + 0.006) * human_kg
    arms = [model.body(f"{p}_r").id for p in ("upper_arm", "forearm")]
    assert model.body_mass[arms].sum() == pytest.approx(arm_kg)
    centre = mass @ com / mass.sum()
    assert centre[2] - hip_z == pytest.approx(hat.com_from_proximal_m)
    assert centre[0] == pytest.approx(0.0, abs=1e-12)
    # About the y axis through the HAT's COM: each body's own inertia (its principal
    # frame is the world's at qpos0) plus the parallel-axis term in the sagittal plane.
    inertia = sum(
        model.body_inertia[i, 1] + m * ((c[0] - centre[0]) ** 2 + (c[2] - centre[2]) ** 2)
        for i, m, c in zip(ids, mass, com, strict=True)
    )
    assert inertia == pytest.approx(hat.transverse_inertia_kgm2)
    # Control: the arms really are separate bodies, with mass of their own.
    assert model.body_mass[model.body("trunk").id] < hat.mass_kg - seg["pelvis"].mass_kg - 7


class Passive:
    """The exoskeleton switched off: no torque at any of its joints."""

    name = "passive"

    def reset(self):
        pass

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        return np.zeros((2, 3))


def test_the_trunk_servo_holds_the_seated_trunk_with_the_exoskeleton_passive(physics):
    """The exoskeleton has no torque at the lumbar joint: the human's servo alone holds
    the trunk on the pelvis at its seated angle, against gravity.

    With the exoskeleton holding the legs at the seated angles, the trunk stays within
    0.1 deg (0.08 while the thighs settle on the seat) and the servo's torque is the
    trunk's gravity torque. With the exoskeleton passive, nothing holds the pelvis on the
    hips (the human's hips are the exoskeleton's job in this plant): it tips forward to
    the hip limit (at about 1.3 s), the impact swings the trunk by about 6 deg, and the
    servo brings it back to its seated angle on the pelvis (0.03 deg at 3 s).
    """
    physics.reset_to_keyframe("seated")
    legs, trunk = physics.seated_posture()
    reference = constant_reference(legs, 3.0, trunk_rad=trunk)
    hold = {}
    for exoskeleton in (JointPD(), Passive()):
        physics.reset_to_keyframe("seated")
        loop = ClosedLoop(physics, exoskeleton, reference, error_bound_rad=np.pi)
        loop.run(loop.n_ticks)
        log = loop.log()
        trunk_error_deg = np.rad2deg(log["qpos"][:, physics.trunk_qpos_index] - trunk)
        hold[exoskeleton.name] = (log, trunk_error_deg, physics.data.qfrc_bias.copy())
    log, trunk_error_deg, bias = hold["joint_pd"]
    assert np.abs(trunk_error_deg).max() < 0.1
    # The arms' servos hold them hanging (their reference, 0) within 0.1 deg too, their
    # torque the arms' gravity torque (here, hanging, about zero).
    arms = physics.human_qpos_index[1:]
    assert np.abs(np.rad2deg(log["qpos"][:, arms])).max() < 0.1
    np.testing.assert_allclose(log["arm_torque"][-1], bias[physics.human_dof_index[1:]], atol=0.05)
    assert log["trunk_torque"][-1] == pytest.approx(bias[physics.trunk_dof_index], rel=0.01)
    log, trunk_error_deg, _ = hold["passive"]
    assert np.all(log["torque"] == 0.0)
    assert np.rad2deg(log["q"][-1, :, 0]).min() > 120.0  # the pelvis tipped onto the thighs
    assert abs(trunk_error_deg[-1]) < 0.5


def test_a_run_starts_at_the_references_first_sample(plant_cfg, joint_pd):
    """The plant is seated at the reference's first sample: zero error at t = 0; a plant
    seated elsewhere is refused with a one-line error."""
    q0, trunk0 = np.deg2rad([70.0, 88.0, 18.0]), np.deg2rad(20.0)
    reference = constant_reference(q0, 0.2, trunk_rad=trunk0)
    physics = SitToStandPhysics.from_config(plant_cfg, reference.seated_posture_deg())
    rollout = simulate(physics, joint_pd, reference)
    assert np.abs(rollout.error[0]).max() < 1e-12
    assert rollout.trunk[0] == pytest.approx(trunk0, abs=1e-12)
    elsewhere = SitToStandPhysics.from_config(plant_cfg, plant_cfg.postures_deg.seated)
    with pytest.raises(PlantConfigError, match="is not the reference's first sample"):
        SitToStand(reference, joint_pd).initialize_episode(elsewhere)


def test_the_centre_of_pressure_flags_a_run_that_tips_backwards(physics, joint_pd):
    """Upright, the feet's centre of pressure is on the soles; held leaning back (hips,
    ankles and trunk extended, the centre of mass behind the heels) the welded feet hold
    the body up, and the check flags it: the person would fall backwards."""
    model = physics.model.ptr
    found = {}
    for name, legs_deg, trunk_deg in (("upright", [0, 0, 0], 0), ("leaning", [-20, 0, -10], -20)):
        legs, trunk = np.deg2rad(legs_deg), np.deg2rad(trunk_deg)
        physics.reset_to_keyframe("seated")  # the seat sits low, out of the standing body's way
        physics.set_posture(legs, trunk)
        loop = ClosedLoop(physics, joint_pd, constant_reference(legs, 1.0, trunk_rad=trunk))
        loop.run(loop.n_ticks)
        log = loop.log()
        found[name] = rollout_centre_of_pressure(
            model, log["t"], log["qpos"], log["qvel"], log["actuator_force"], lambda k: 0.0
        )
    assert found["upright"].seconds_outside == 0.0
    leaning = found["leaning"].after(0.1)  # once the hold has caught the body
    heel = leaning.support.heel_x_m
    assert leaning.seconds_outside == pytest.approx(0.9, abs=0.011)
    assert np.all(leaning.x < heel) and np.all(leaning.fz > 0)  # pushing, behind the heels


def test_the_kept_mjcf_text_is_the_builders_and_follows_every_value(plant_cfg):
    """``model_xml`` keeps the text per distinct arguments: the builder's own text, and a
    config changed in place (as a study's cells change theirs) gets its own."""
    from sts_repro.model.builder import build_model, model_xml

    seated = plant_cfg.postures_deg.seated
    cfg = OmegaConf.create(OmegaConf.to_container(plant_cfg, resolve=True))
    first = model_xml(cfg, seated)
    assert first == build_model(cfg, seated).to_xml_string()
    assert model_xml(cfg, seated) is first
    cfg.subject.mass_kg = 80.0
    heavier = model_xml(cfg, seated)
    assert heavier != first
    assert heavier == build_model(cfg, seated).to_xml_string()
    friction = {
        "coulomb_nm": {"hip": 1.0, "knee": 1.0, "ankle": 1.0},
        "viscous_nms_per_rad": {"hip": 0.0, "knee": 0.0, "ankle": 0.0},
    }
    assert model_xml(cfg, seated, friction) != heavier
    assert model_xml(cfg, {**seated, "knee": float(seated["knee"]) + 1.0}) != heavier
