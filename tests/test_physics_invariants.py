"""Physical invariants of the ground reaction: a body at rest is pushed by its weight at
the projection of its centre of mass; a moving one by its mass times the acceleration of
its centre of mass, less gravity (Newton's second law for the whole tree); and the soles
and the time off them by hand."""

import mujoco
import numpy as np
import pytest
from dm_control import mjcf
from omegaconf import OmegaConf

from sts_repro.ground import (
    CentreOfPressure,
    FeetWrench,
    SupportPolygon,
    reference_centre_of_pressure,
    rollout_centre_of_pressure,
)
from sts_repro.model import build_model, posture_qpos

from .conftest import CONF_DIR

TOTAL_KG, HEIGHT_M = 75.0, 1.75


@pytest.fixture(scope="module")
def model():
    """The default plant, compiled once (``conf/plant/default.yaml`` as it is)."""
    cfg = OmegaConf.load(CONF_DIR / "plant" / "default.yaml")
    del cfg["defaults"]
    root = build_model(cfg, cfg.postures_deg.seated)
    return mjcf.Physics.from_mjcf_model(root).model.ptr


def symmetric_qpos(model, hip, knee, ankle, trunk=0.0, shoulder=0.0, elbow=0.0):
    """A symmetric posture, degrees (both legs alike closes the loop exactly)."""
    posture = dict(hip=hip, knee=knee, ankle=ankle, trunk=trunk, shoulder=shoulder, elbow=elbow)
    return posture_qpos(model, posture)


def centre_of_mass(model, qpos):
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return model.body_mass @ data.xipos / model.body_mass.sum()


def weight_n(model):
    return -model.opt.gravity[2] * model.body_mass.sum()


POSTURES = [
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # upright
    (60.0, 80.0, 15.0, 20.0, 0.0, 0.0),  # crouched, leaning forward
    (10.0, 5.0, -8.0, -5.0, 40.0, 30.0),  # leaning back, arms forward
]


@pytest.mark.parametrize("posture", POSTURES)
def test_at_rest_the_ground_pushes_the_weight_at_the_centre_of_mass(model, posture):
    qpos = symmetric_qpos(model, *posture)
    n = 3
    zeros = np.zeros((n, model.nv))
    cop = reference_centre_of_pressure(
        model, np.arange(n) * 1e-3, np.tile(qpos, (n, 1)), zeros, zeros
    )
    com = centre_of_mass(model, qpos)
    assert model.body_mass.sum() == pytest.approx(TOTAL_KG, rel=1e-12)
    np.testing.assert_allclose(cop.fz, weight_n(model), rtol=1e-9)
    np.testing.assert_allclose(cop.x, com[0], atol=1e-9)
    np.testing.assert_allclose(cop.y, com[1], atol=1e-9)
    assert abs(com[1]) < 1e-9  # symmetric: on the midline
    np.testing.assert_array_equal(cop.t, np.arange(n) * 1e-3)
    assert cop.dt_s == pytest.approx(1e-3, rel=1e-12)


def test_a_moving_body_is_pushed_by_m_times_its_centre_of_mass_acceleration(model):
    # q(t) = q0 + v t + a t^2 / 2 on every hinge of the symmetric motion: the ground's
    # force is m (a_com - g), a_com by central differences of the centre of mass.
    q0 = np.array([40.0, 60.0, 10.0, 10.0, 5.0, 5.0])
    v = np.array([-30.0, -50.0, -5.0, 10.0, 20.0, -10.0])
    a = np.array([-100.0, -150.0, 30.0, 40.0, -20.0, 50.0])

    def qpos_at(t):
        return symmetric_qpos(model, *(q0 + v * t + 0.5 * a * t**2))

    h = 1e-4
    com = [centre_of_mass(model, qpos_at(t)) for t in (-h, 0.0, h)]
    a_com = (com[0] - 2 * com[1] + com[2]) / h**2
    # The state's rates by the same map, linear in the angles (every dof is a hinge).
    zero = symmetric_qpos(model, *np.zeros(6))
    qvel = symmetric_qpos(model, *v) - zero
    qacc = symmetric_qpos(model, *a) - zero
    assert model.nq == model.nv and np.all(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    cop = reference_centre_of_pressure(
        model, np.array([0.0, 1e-3]), np.tile(qpos_at(0.0), (2, 1)),
        np.tile(qvel, (2, 1)), np.tile(qacc, (2, 1)),
    )  # fmt: skip
    mass = model.body_mass.sum()
    assert cop.fz[0] == pytest.approx(mass * a_com[2] + weight_n(model), rel=1e-5)
    assert abs(a_com[2]) * mass > 0.05 * weight_n(model)  # the motion moves the force


def test_every_nth_sample_of_a_reference(model):
    qpos = symmetric_qpos(model, 30.0, 40.0, 5.0)
    n = 21  # the last sample is one: samples 0, 10 and 20
    zeros = np.zeros((n, model.nv))
    t = 1.0 + np.arange(n) * 2e-3
    cop = reference_centre_of_pressure(model, t, np.tile(qpos, (n, 1)), zeros, zeros, every=10)
    np.testing.assert_array_equal(cop.t, t[[0, 10, 20]])
    assert cop.dt_s == pytest.approx(0.02, rel=1e-12)


def test_a_recorded_run_held_still_is_pushed_at_its_centre_of_mass(model):
    # Every dof's applied force is its bias force: at rest the tree does not accelerate,
    # the weld carries nothing, and the world holds the weight under the centre of mass.
    # ctrl[k + 1] is the control over tick k; ctrl[0] (before any command) must not count.
    qpos = symmetric_qpos(model, 50.0, 70.0, 10.0, 15.0)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    bias = data.qfrc_bias.copy()
    n = 22  # samples 0, 10 and 20 (the last tick has no control after it)
    t = 1.0 + np.arange(n) * 1e-3
    ctrl = np.full((n, model.nu), 500.0)
    ctrl[[1, 11, 21]] = 0.0  # the controls over the sampled ticks
    cop = rollout_centre_of_pressure(
        model, t, np.tile(qpos, (n, 1)), np.zeros((n, model.nv)), ctrl, lambda k: bias
    )
    np.testing.assert_array_equal(cop.t, t[[0, 10, 20]])
    assert cop.dt_s == pytest.approx(0.01, rel=1e-12)
    assert cop.support == SupportPolygon.of(model)
    com = centre_of_mass(model, qpos)
    np.testing.assert_allclose(cop.fz, weight_n(model), rtol=1e-6)
    np.testing.assert_allclose(cop.x, com[0], atol=1e-6)
    np.testing.assert_allclose(cop.y, com[1], atol=1e-6)
    # The applied force of the tick counts: without it the body falls and the force drops.
    falling = rollout_centre_of_pressure(
        model, t, np.tile(qpos, (n, 1)), np.zeros((n, model.nv)), np.zeros_like(ctrl),
        lambda k: np.zeros(model.nv),
    )  # fmt: skip
    assert not np.allclose(falling.fz, weight_n(model), rtol=1e-3)


def test_the_feet_wrench_of_a_body_at_rest(model):
    qpos = symmetric_qpos(model, 20.0, 30.0, 5.0)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    data.qfrc_applied[:] = data.qfrc_bias
    mujoco.mj_forward(model, data)
    force, torque = FeetWrench(model)(data)
    com = centre_of_mass(model, qpos)
    np.testing.assert_allclose(force, [0.0, 0.0, weight_n(model)], atol=1e-6)
    # The weight's moment about the origin, balanced: M = com x F.
    np.testing.assert_allclose(torque, np.cross(com, force), atol=1e-6)


def test_the_soles_by_hand(model):
    # Foot length 0.152 H, the heel 0.20 of it behind the ankle (at x = 0); each sole
    # 0.09 m wide, centred under its hip, 0.05 H either side of the midline.
    support = SupportPolygon.of(model)
    length = 0.152 * HEIGHT_M
    assert support.heel_x_m == pytest.approx(-0.2 * length, abs=1e-12)
    assert support.toe_x_m == pytest.approx(0.8 * length, abs=1e-12)
    assert support.left_y_m == pytest.approx(0.05 * HEIGHT_M + 0.045, abs=1e-12)
    assert support.right_y_m == pytest.approx(-(0.05 * HEIGHT_M + 0.045), abs=1e-12)


SOLES = SupportPolygon(heel_x_m=-0.05, toe_x_m=0.2, right_y_m=-0.1, left_y_m=0.1)


def test_distance_outside_the_soles_by_hand():
    x = np.array([0.0, -0.05, 0.2, -0.08, 0.24, 0.0, 0.0, 0.23, -0.09])
    y = np.array([0.0, 0.1, -0.1, 0.0, 0.0, 0.13, -0.12, 0.14, -0.13])
    expected = [0.0, 0.0, 0.0, 0.03, 0.04, 0.03, 0.02, 0.05, 0.05]
    np.testing.assert_allclose(SOLES.distance_outside_m(x, y), expected, atol=1e-12)


def test_time_off_the_soles_and_after():
    t = np.arange(6) * 0.01
    x = np.array([0.0, 0.3, np.nan, 0.1, -0.2, 0.0])
    y = np.zeros(6)
    fz = np.array([700.0, 700.0, -5.0, 0.0, 700.0, 700.0])
    cop = CentreOfPressure(t, x, y, fz, SOLES, 0.01)
    # Off the soles at 1 (0.1 m past the toe) and 4 (0.15 m behind the heel); pulling at
    # 2; no push at 3 (fz = 0 is not pushing).
    assert cop.outside.tolist() == [False, True, True, True, True, False]
    assert cop.seconds_outside == pytest.approx(0.04, rel=1e-12)
    assert cop.max_distance_outside_m == pytest.approx(0.15, rel=1e-12)
    later = cop.after(0.03)
    np.testing.assert_array_equal(later.t, t[3:])
    np.testing.assert_array_equal(later.fz, fz[3:])
    np.testing.assert_array_equal(later.x, x[3:])
    np.testing.assert_array_equal(later.y, y[3:])
    assert later.support == SOLES and later.dt_s == 0.01
    assert later.seconds_outside == pytest.approx(0.02, rel=1e-12)
    assert cop.after(0.011).t[0] == 0.02
    never = CentreOfPressure(t[:2], x[:2], y[:2], np.array([0.0, -1.0]), SOLES, 0.01)
    assert np.isnan(never.max_distance_outside_m)
    inside = CentreOfPressure(t[:1], x[:1], y[:1], fz[:1], SOLES, 0.01)
    assert inside.max_distance_outside_m == 0.0 and inside.seconds_outside == 0.0


def test_an_asymmetric_body_and_a_light_push(model):
    # One hip rotated: the centre of mass leaves the midline, and the ground pushes under
    # it in y too. Under a gravity of 0.01 m/s^2 the push is 0.75 N, still a push.
    qpos = symmetric_qpos(model, 40.0, 60.0, 10.0)
    qpos[model.joint("hip_rotation_l").qposadr[0]] = 0.3
    zeros = np.zeros((2, model.nv))
    t = np.array([0.0, 1e-3])
    cop = reference_centre_of_pressure(model, t, np.tile(qpos, (2, 1)), zeros, zeros)
    com = centre_of_mass(model, qpos)
    assert abs(com[1]) > 0.01
    np.testing.assert_allclose(cop.x, com[0], atol=1e-9)
    np.testing.assert_allclose(cop.y, com[1], atol=1e-9)
    assert cop.support == SupportPolygon.of(model)
    gravity = model.opt.gravity.copy()
    model.opt.gravity[:] = [0.0, 0.0, -0.01]
    try:
        light = reference_centre_of_pressure(model, t, np.tile(qpos, (2, 1)), zeros, zeros)
    finally:
        model.opt.gravity[:] = gravity
    np.testing.assert_allclose(light.fz, 0.01 * model.body_mass.sum(), rtol=1e-9)
    np.testing.assert_allclose(light.x, com[0], atol=1e-9)
