"""The rollout's record: what a short closed-loop run logs tick by tick (the gain scale
an agent step chose over its ticks), the .npz round trip, the stride, and the inputs a
replay applies (the torques of the tick that ended there, the disturbance over its
window, a helper's torque)."""

import numpy as np
import pytest

from sts_repro.evaluation.rollout import (
    NPZ_ARRAYS,
    EstimateRecord,
    Rollout,
    RolloutFileError,
    estimate_record,
    replay_inputs,
    simulate,
)
from sts_repro.ground import CentreOfPressure, SupportPolygon
from sts_repro.task import Disturbance

from .conftest import JointPD, constant_reference

K = 7


def planted(seed=None, diverged_time_s=None, with_options=True):
    """A record whose every array is distinct, tick by tick."""
    t = np.arange(K) * 1e-3
    q = np.arange(K * 6, dtype=float).reshape(K, 2, 3) * 0.01
    q_ref = np.arange(K * 3, dtype=float).reshape(K, 3) * 0.02
    torque = np.arange(K * 6, dtype=float).reshape(K, 2, 3) + 100.0
    qpos = np.arange(K * 4, dtype=float).reshape(K, 4)
    phase = np.array([0, 0, 1, 2, 2, 3, 4])
    options = {}
    if with_options:
        options = dict(
            trunk=np.linspace(0.0, 0.6, K),
            trunk_ref=np.linspace(0.1, 0.7, K),
            trunk_torque=np.linspace(-5.0, 5.0, K),
            qvel=np.arange(K * 4, dtype=float).reshape(K, 4) * -1.0,
            cop=CentreOfPressure(
                t[::3], np.array([0.01, 0.02, 0.5]), np.zeros(3), np.array([700.0, 1.0, 2.0]),
                SupportPolygon(-0.05, 0.2, -0.13, 0.13), 3e-3,
            ),
            estimate=EstimateRecord(
                np.ones((K, 2, 3)), np.full((K, 2, 3), 2.0), np.arange(K * 6.0).reshape(K, 2, 3),
                np.array([1.0, 2.0, 3.0]), "deg",
            ),
        )  # fmt: skip
    gain_scale = np.arange(K * 9, dtype=float).reshape(K, 3, 3) if with_options else None
    return Rollout(
        "pid", t, q, q_ref, torque, qpos, phase, gain_scale, diverged_time_s is not None,
        diverged_time_s, seed=seed, **options,
    )  # fmt: skip


def test_error_and_name():
    run = planted()
    np.testing.assert_array_equal(run.error, run.q - run.q_ref[:, None, :])
    assert run.error[3, 1, 2] == pytest.approx(0.01 * (3 * 6 + 5) - 0.02 * (3 * 3 + 2))
    assert run.run_name == "pid"
    assert planted(seed=4).run_name == "pid_seed4"
    assert planted(seed=0).run_name == "pid_seed0"


def test_the_npz_round_trip_keeps_every_array(tmp_path):
    run = planted(seed=2, diverged_time_s=0.004)
    path = run.to_npz(tmp_path / "run.npz")
    with np.load(path) as arrays:
        assert set(NPZ_ARRAYS) <= set(arrays.files)
        np.testing.assert_allclose(arrays["error_deg"], np.rad2deg(run.error), rtol=1e-12)
        assert float(arrays["cop_outside_s"]) == pytest.approx(run.cop.seconds_outside)
        np.testing.assert_array_equal(arrays["trunk_torque_nm"], run.trunk_torque)
    back = Rollout.from_npz(path)
    assert (back.controller, back.seed, back.diverged, back.diverged_time_s) == (
        "pid",
        2,
        True,
        0.004,
    )
    for name in ("t", "q", "q_ref", "torque", "qpos", "phase", "gain_scale"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    for name in ("trunk", "trunk_ref", "trunk_torque"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    for name in ("t", "x", "y", "fz"):
        np.testing.assert_array_equal(getattr(back.cop, name), getattr(run.cop, name))
    assert back.cop.support == run.cop.support and back.cop.dt_s == run.cop.dt_s
    for name in ("f_hat", "f_true", "h_sq", "a"):
        np.testing.assert_array_equal(getattr(back.estimate, name), getattr(run.estimate, name))
    assert back.estimate.error_unit == "deg"


def test_a_bare_record_round_trips_without_its_options(tmp_path):
    run = planted(with_options=False)
    back = Rollout.from_npz(run.to_npz(tmp_path / "bare.npz"))
    assert back.seed is None and back.diverged is False and back.diverged_time_s is None
    assert back.gain_scale is None and back.trunk is None and back.trunk_torque is None
    assert back.cop is None and back.estimate is None
    with np.load(tmp_path / "bare.npz") as arrays:
        assert np.isnan(arrays["diverged_time_s"])
        assert "seed" not in arrays.files and "gain_scale" not in arrays.files


def test_a_bad_npz_is_named(tmp_path):
    run = planted(with_options=False)
    path = run.to_npz(tmp_path / "run.npz")
    with np.load(path) as arrays:
        data = {name: arrays[name] for name in arrays.files if name != "phase"}
    np.savez(tmp_path / "short.npz", **data)
    with pytest.raises(RolloutFileError, match=r"short\.npz: missing array 'phase'"):
        Rollout.from_npz(tmp_path / "short.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(RolloutFileError, match=r"junk\.npz: not a readable \.npz"):
        Rollout.from_npz(tmp_path / "junk.npz")


def test_every_keeps_every_nth_tick_of_every_array():
    run = planted()
    thin = run.every(3)
    ticks = [0, 3, 6]
    for name in ("t", "q", "q_ref", "torque", "qpos", "phase", "gain_scale"):
        np.testing.assert_array_equal(getattr(thin, name), getattr(run, name)[ticks])
    for name in ("trunk", "trunk_ref", "trunk_torque", "qvel"):
        np.testing.assert_array_equal(getattr(thin, name), getattr(run, name)[ticks])
    for name in ("f_hat", "f_true", "h_sq"):
        np.testing.assert_array_equal(
            getattr(thin.estimate, name), getattr(run.estimate, name)[ticks]
        )
    np.testing.assert_array_equal(thin.estimate.a, run.estimate.a)
    bare = planted(with_options=False).every(2)
    assert bare.gain_scale is None and bare.trunk is None and bare.estimate is None
    assert len(bare.t) == 4


def test_no_estimate_record_without_an_estimator():
    assert estimate_record(JointPD(), np.zeros((3, 2, 3)), np.zeros((3, 2, 3)), 1e-3) is None


class _DegreeEstimator:
    error_unit = "deg"
    a = np.array([1.0, 2.0, 0.5])

    def estimate_record(self):
        n = 10  # more calls than ticks: only the first K - 1 are kept
        return np.full((n, 2, 3), 4.0), np.full((n, 2, 3), 0.3)


def test_the_lumped_term_in_degrees():
    # qd grows 0.01 rad/s per 1 ms tick: qdd = 10 rad/s^2 = 572.96 deg/s^2; tau 2 Nm.
    k = 4
    qd = np.arange(k)[:, None, None] * np.full((k, 2, 3), 0.01)
    torque = np.full((k, 2, 3), 2.0)
    record = estimate_record(_DegreeEstimator(), qd, torque, 1e-3)
    qdd_deg = np.rad2deg(10.0)
    np.testing.assert_allclose(
        record.f_true[1:], np.broadcast_to(qdd_deg - _DegreeEstimator.a * 2.0, (3, 2, 3)), rtol=1e-9
    )
    assert record.f_hat.shape == (k, 2, 3) and np.all(record.f_hat[1:] == 4.0)
    assert np.all(record.f_hat[0] == 0.0) and np.isnan(record.h_sq[0]).all()
    np.testing.assert_array_equal(record.h_sq[1:], 0.3)
    assert record.error_unit == "deg"


class _ScheduledPD(JointPD):
    """A joint PD that takes a gain schedule (what the scheduler drives)."""

    name = "scheduled_pd"
    constant_gain_scale = np.full((3, 3), 1.25)

    def __init__(self):
        super().__init__()
        self.scales = []

    def set_gain_scale(self, scale):
        self.scales.append(np.array(scale))


def test_a_short_run_logs_every_tick(physics):
    physics.reset_to_keyframe("seated")
    q = np.array(physics.data.qpos[physics.qpos_index[0]])
    trunk = float(physics.data.qpos[physics.trunk_qpos_index])
    reference = constant_reference(q, duration_s=0.06, trunk_rad=trunk)
    run = simulate(physics, JointPD(), reference, seed=3)
    n = len(reference)
    assert run.controller == "joint_pd" and run.seed == 3 and not run.diverged
    assert len(run.t) == n and run.q.shape == (n, 2, 3) and run.torque.shape == (n, 2, 3)
    np.testing.assert_allclose(run.t, reference.t, atol=1e-12)
    np.testing.assert_array_equal(run.q_ref, reference.q)
    np.testing.assert_array_equal(run.phase, reference.phase)
    np.testing.assert_array_equal(run.trunk, run.qpos[:, physics.trunk_qpos_index])
    np.testing.assert_array_equal(run.trunk_ref, reference.trunk_q)
    assert run.gain_scale is None and run.estimate is None
    assert run.qvel.shape == (n, physics.model.nv) and run.trunk_torque.shape == (n,)
    # Held at the seated posture: the error stays small.
    assert np.abs(run.error).max() < np.deg2rad(1.0)


def test_the_scheduled_scale_holds_over_its_agent_step(physics):
    physics.reset_to_keyframe("seated")
    q = np.array(physics.data.qpos[physics.qpos_index[0]])
    trunk = float(physics.data.qpos[physics.trunk_qpos_index])
    reference = constant_reference(q, duration_s=0.06, trunk_rad=trunk)
    actions = iter([np.full((3, 3), -1.0), np.full((3, 3), 0.5), np.full((3, 3), 1.0)])
    run = simulate(physics, _ScheduledPD(), reference, scheduler=lambda obs, c: next(actions))
    # Three 20-tick agent steps over 61 ticks: tick 0 and 1..20 at the first action's
    # scale (1 - 0.5), 21..40 at 1.25, 41..60 at 1.5.
    expected = np.repeat([0.5, 1.25, 1.5], [21, 20, 20])
    np.testing.assert_allclose(run.gain_scale[:, 0, 0], expected)
    assert run.gain_scale.shape == (61, 3, 3)
    # Without a scheduler the controller runs its constant schedule (1.25 here: action 0.5).
    controller = _ScheduledPD()
    simulate(physics, controller, reference)
    np.testing.assert_allclose(controller.scales[0], 1.25)
    with pytest.raises(ValueError, match="controller 'joint_pd' has no gain schedule input"):
        simulate(physics, JointPD(), reference, scheduler=lambda obs, c: np.zeros((3, 3)))


def test_replay_applies_the_logged_torques_the_disturbance_and_the_helper(physics):
    run = planted()
    k = len(run.t)
    run.arm_torque = np.arange(k * 4, dtype=float).reshape(k, 4) + 1000.0
    run.human_torque = np.arange(k * 6, dtype=float).reshape(k, 2, 3) + 2000.0
    run.qvel = np.zeros((k, physics.model.nv))
    disturbance = Disturbance("knee", 12.5, start_s=0.002, duration_s=0.003, sides=("left",))
    ctrl, applied = replay_inputs(physics, run, disturbance)
    assert ctrl.shape == (k, physics.model.nu)
    np.testing.assert_array_equal(ctrl[:, physics.actuator_index.ravel()], run.torque.reshape(k, 6))
    np.testing.assert_array_equal(ctrl[:, physics.trunk_actuator_index], run.trunk_torque)
    np.testing.assert_array_equal(ctrl[:, physics.human_actuator_index[1:]], run.arm_torque)
    left_knee = physics.dof_index[1, 1]
    helper = physics.dof_index
    for tick in range(k - 1):
        force = applied(tick).copy()
        # The helper's torque logged over the tick that ended at tick + 1.
        np.testing.assert_array_equal(
            force[helper] - (12.5 if 2 <= tick < 5 else 0.0) * (helper == left_knee),
            run.human_torque[tick + 1],
        )
        others = np.ones(physics.model.nv, dtype=bool)
        others[helper.ravel()] = False
        assert np.all(force[others] == 0.0)
    # Without a disturbance or a helper nothing is applied.
    run.human_torque = None
    _, applied = replay_inputs(physics, run)
    assert not np.any(applied(3))
    run.qvel = None
    with pytest.raises(ValueError, match="rollout 'pid' has no qvel or trunk torque to replay"):
        replay_inputs(physics, run)


def test_the_default_bound_is_30_degrees(physics):
    # A jump of 29.5 deg at tick 5 is within the default bound, one of 30.5 deg past it.
    physics.reset_to_keyframe("seated")
    q = np.array(physics.data.qpos[physics.qpos_index[0]])
    trunk = float(physics.data.qpos[physics.trunk_qpos_index])
    for jump_deg, diverged in ((29.5, False), (30.5, True)):
        reference = constant_reference(q, duration_s=0.02, trunk_rad=trunk)
        reference.q[5:, 0] += np.deg2rad(jump_deg)
        assert simulate(physics, JointPD(), reference).diverged is diverged
