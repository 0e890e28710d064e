"""The closed loop's uncertainty models tick by tick on known signals: the encoder's
quantum, the difference velocity through its low-pass, the noise, the human's servos,
the command's clip, delay and lag, the external torques, and the levels' checks. The
kernels are called directly (compiled, or as plain Python under mutation testing)."""

import math
import re

import mujoco
import numpy as np
import pytest

from sts_repro.evaluation.rollout import simulate
from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.task import ClosedLoop, Disturbance
from sts_repro.task.actuation import Actuation
from sts_repro.task.human import HumanAssist, _human_servo_gains
from sts_repro.task.levels import _level, _whole_ticks
from sts_repro.task.sensing import Sensing
from sts_repro.task.tick import (
    _command,
    _gather_sensed_state_and_hold_human,
    _gather_state_and_hold_human,
)

from .conftest import JointPD, constant_reference

# ---------------------------------------------------------------------------- the state


def plant_state():
    """qpos / qvel of 12 dofs: the six leg angles at 0..5 and 6..11, one human joint at
    qpos 6, dof 7, actuator 9."""
    qpos = np.linspace(0.1, 1.2, 12)
    qvel = np.linspace(-0.6, 0.5, 12)
    qpos_index = np.array([[0, 1, 2], [3, 4, 5]])
    dof_index = np.array([[6, 7, 8], [9, 10, 11]])
    return qpos, qvel, qpos_index, dof_index


def human_arrays(n_ticks=3):
    human_index = np.array([[6, 7, 9]])  # qpos address, dof address, actuator
    human_gains = np.array([[300.0, 35.0]])
    human_ref = np.zeros((n_ticks, 1, 2))
    human_ref[:, 0] = [[0.9, 0.2], [1.0, -0.1], [0.5, 0.0]][:n_ticks]
    return human_index, human_gains, human_ref


def test_the_state_and_the_human_servo_by_hand():
    qpos, qvel, qpos_index, dof_index = plant_state()
    q, qd = np.zeros((2, 3)), np.zeros((2, 3))
    bias = np.arange(12, dtype=float) * 0.5
    ctrl = np.zeros(11)
    human_index, gains, ref = human_arrays()
    _gather_state_and_hold_human(
        qpos, qvel, qpos_index, dof_index, q, qd, bias, human_index, gains, ref, 1, ctrl
    )
    np.testing.assert_array_equal(q, qpos[qpos_index])
    np.testing.assert_array_equal(qd, qvel[dof_index])
    # K (theta_ref - theta) + B (omega_ref - omega) + b at tick 1's reference.
    expected = 300.0 * (1.0 - qpos[6]) + 35.0 * (-0.1 - qvel[7]) + bias[7]
    assert ctrl[9] == pytest.approx(expected, rel=1e-12)
    assert np.count_nonzero(ctrl) == 1


def sensed(params, q_true_ticks, qd_true=None, noise=None):
    """Run the sensed kernel over the ticks of ``q_true_ticks`` ((n, 2, 3) true angles)."""
    n = len(q_true_ticks)
    qpos_index = np.array([[0, 1, 2], [3, 4, 5]])
    dof_index = qpos_index.copy()
    human_index = np.zeros((0, 3), dtype=np.int64)
    human_gains, human_ref = np.zeros((0, 2)), np.zeros((n, 0, 2))
    state = np.zeros((2, 2, 3))
    state[0] = np.nan
    noise = np.zeros((0, 2, 2, 3)) if noise is None else noise
    out_q, out_qd = [], []
    for k in range(n):
        qpos = q_true_ticks[k].ravel().copy()
        qvel = np.zeros(6) if qd_true is None else qd_true[k].ravel().copy()
        q_true, qd_t, q, qd = (np.zeros((2, 3)) for _ in range(4))
        _gather_sensed_state_and_hold_human(
            qpos, qvel, qpos_index, dof_index, q_true, qd_t, np.zeros(6), human_index,
            human_gains, human_ref, k, np.zeros(1), q, qd, params, state, noise,
        )  # fmt: skip
        np.testing.assert_array_equal(q_true, q_true_ticks[k])
        out_q.append(q.copy())
        out_qd.append(qd.copy())
    return np.array(out_q), np.array(out_qd)


def test_the_encoder_rounds_to_its_quantum():
    # 1000 counts per revolution: a quantum of 2 pi / 1000 = 6.2832 mrad; angles rounded
    # to the nearest count, half a count up.
    quantum = 2 * np.pi / 1000
    params = Sensing(counts_per_rev=1000).kernel_params(1e-3)
    assert params[0] == pytest.approx(quantum, rel=1e-15)
    angles = np.array([[0.0, 0.4 * quantum, 0.6 * quantum], [-0.6 * quantum, 2.5 * quantum, 1.0]])
    q, qd = sensed(params, angles[None], qd_true=np.full((1, 2, 3), 0.7))
    expected = quantum * np.array([[0, 0, 1], [-1, 3, round(1.0 / quantum)]])
    np.testing.assert_allclose(q[0], expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(qd[0], 0.7)  # velocity="state": the true one


def test_the_difference_velocity_through_its_low_pass():
    # q rises 2 mrad per 1 ms tick: the backward difference is 2 rad/s from the second
    # tick on (0 at the first, with no earlier sample), through v += alpha (r - v).
    sensing = Sensing(velocity="difference", velocity_cutoff_hz=50.0)
    params = sensing.kernel_params(1e-3)
    alpha = 1 - math.exp(-2 * math.pi * 50.0 * 1e-3)
    assert params[1] == 1.0 and params[2] == pytest.approx(alpha, rel=1e-12)
    assert params[3] == 1e-3
    ticks = np.arange(5)[:, None, None] * 2e-3 * np.ones((5, 2, 3))
    _, qd = sensed(params, ticks, qd_true=np.full((5, 2, 3), 99.0))
    v, expected = 0.0, []
    for k in range(5):
        rate = 0.0 if k == 0 else 2.0
        v = v + alpha * (rate - v)
        expected.append(v)
    np.testing.assert_allclose(qd[:, 0, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(qd[:, 1, 2], expected, rtol=1e-9)
    # No cutoff: the raw difference.
    raw = Sensing(velocity="difference").kernel_params(1e-3)
    assert raw[2] == 1.0
    _, qd = sensed(raw, ticks)
    np.testing.assert_allclose(qd[:, 0, 1], [0.0, 2.0, 2.0, 2.0, 2.0], rtol=1e-9)


def test_the_noise_adds_to_the_sensed_angle_and_velocity():
    params = Sensing().kernel_params(1e-3)
    assert params.tolist() == [0.0, 0.0, 1.0, 1e-3]
    noise = np.zeros((2, 2, 2, 3))
    noise[1, 0, 1, 2] = 0.01  # tick 1, angle, left ankle
    noise[1, 1, 0, 0] = -0.5  # tick 1, velocity, right hip
    angles = np.full((2, 2, 3), 0.3)
    q, qd = sensed(params, angles, qd_true=np.full((2, 2, 3), 1.0), noise=noise)
    np.testing.assert_array_equal(q[0], 0.3)
    assert q[1, 1, 2] == pytest.approx(0.31, rel=1e-12) and q[1, 0, 0] == 0.3
    assert qd[1, 0, 0] == pytest.approx(0.5, rel=1e-12) and qd[1, 1, 2] == 1.0


def test_the_difference_velocity_sees_the_quantised_noisy_angle():
    quantum = 2 * np.pi / 100
    params = Sensing(counts_per_rev=100, velocity="difference").kernel_params(1e-3)
    angles = np.array([0.0, 0.4, 1.6]) * quantum
    ticks = angles[:, None, None] * np.ones((3, 2, 3))
    _, qd = sensed(params, ticks)
    # Sensed 0, 0, 2 quanta: differences 0, 0, 2 quanta per ms.
    np.testing.assert_allclose(qd[:, 0, 0], [0.0, 0.0, 2 * quantum / 1e-3], rtol=1e-9)


# ---------------------------------------------------------------------------- the command


def command(torques, params, delay_ticks=0, limits=(200.0, 200.0, 120.0), external=None):
    dof_index = np.array([[0, 1, 2], [3, 4, 5]])
    buffer = np.zeros((delay_ticks, 2, 3))
    lag = np.zeros((2, 3))
    external = np.zeros((0, 2, 3)) if external is None else external
    out, applied_ticks = [], []
    for k, torque in enumerate(torques):
        ctrl, applied = np.zeros((2, 3)), np.full(6, -1.0)
        _command(
            np.asarray(torque, dtype=float), ctrl, applied, dof_index, np.asarray(limits),
            params, buffer, lag, external, k,
        )  # fmt: skip
        out.append(ctrl.copy())
        applied_ticks.append(applied.copy())
    return np.array(out), np.array(applied_ticks)


def test_the_command_is_clipped_to_the_limits():
    params = Actuation().kernel_params(1e-3)
    assert params.tolist() == [1.0, 0.0]
    torque = np.array([[250.0, -250.0, 120.0], [-121.0, 199.0, 130.0]])
    ctrl, applied = command([torque], params)
    np.testing.assert_array_equal(ctrl[0], [[200.0, -200.0, 120.0], [-121.0, 199.0, 120.0]])
    assert np.all(applied == -1.0)  # no external torques: qfrc_applied untouched


def test_the_command_arrives_whole_ticks_late():
    params = Actuation(delay_ms=2.0).kernel_params(1e-3)
    torques = [np.full((2, 3), float(k + 1)) for k in range(5)]
    ctrl, _ = command(torques, params, delay_ticks=2)
    # Zero before the first command arrives, then the command of two ticks before.
    np.testing.assert_array_equal(ctrl[:, 0, 0], [0.0, 0.0, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(ctrl[:, 1, 2], [0.0, 0.0, 1.0, 2.0, 3.0])


def test_the_command_through_its_first_order_lag():
    actuation = Actuation(bandwidth_hz=20.0)
    params = actuation.kernel_params(1e-3)
    alpha = 1 - math.exp(-2 * math.pi * 20.0 * 1e-3)
    assert params[0] == pytest.approx(alpha, rel=1e-12) and params[1] == 1.0
    ctrl, _ = command([np.full((2, 3), 10.0)] * 4, params)
    expected = [10.0 * (1 - (1 - alpha) ** (k + 1)) for k in range(4)]
    np.testing.assert_allclose(ctrl[:, 0, 0], expected, rtol=1e-12)
    np.testing.assert_allclose(ctrl[:, 1, 1], expected, rtol=1e-12)
    # Delay and lag together: the lag acts on the delayed command.
    both = Actuation(delay_ms=1.0, bandwidth_hz=20.0).kernel_params(1e-3)
    ctrl, _ = command([np.full((2, 3), 10.0)] * 3, both, delay_ticks=1)
    np.testing.assert_allclose(ctrl[:, 0, 0], [0.0, 10 * alpha, 10 * (1 - (1 - alpha) ** 2)])


def test_the_external_torques_of_the_tick():
    external = np.arange(2 * 6, dtype=float).reshape(2, 2, 3) + 1.0
    _, applied = command([np.zeros((2, 3))] * 2, Actuation().kernel_params(1e-3), external=external)
    np.testing.assert_array_equal(applied[0], external[0].ravel())
    np.testing.assert_array_equal(applied[1], external[1].ravel())


# ---------------------------------------------------------------------------- the levels


def test_levels_are_checked_against_their_rules():
    assert _level(None, "g", "k", ">= 0") is None
    assert _level("2.5", "g", "k", "> 0") == 2.5
    assert _level(0, "g", "k", ">= 0") == 0.0
    assert _level(1, "g", "k", "in [0, 1]") == 1.0 and _level(0, "g", "k", "in [0, 1]") == 0.0
    assert _level(-3.0, "g", "k") == -3.0
    refused = [
        (0.0, "> 0"),
        (-1e-9, ">= 0"),
        (1.01, "in [0, 1]"),
        (-0.01, "in [0, 1]"),
        (float("inf"), ">= 0"),
        (float("nan"), "> 0"),
        (float("inf"), None),
    ]
    for value, rule in refused:
        message = re.escape(f"g.k={value!r} must be {rule or 'finite'}")
        with pytest.raises(PlantConfigError, match=f"^{message}$"):
            _level(value, "g", "k", rule)
    with pytest.raises(PlantConfigError, match=r"^g\.k='fast' is not a number$"):
        _level("fast", "g", "k", "> 0")
    with pytest.raises(PlantConfigError, match=r"^g\.k=\[1\] is not a number$"):
        _level([1], "g", "k", "> 0")


def test_a_delay_is_whole_ticks():
    assert _whole_ticks(3.0, 1e-3, "actuation.delay_ms") == 3
    assert _whole_ticks(0.0, 1e-3, "actuation.delay_ms") == 0
    assert _whole_ticks(4.0, 2e-3, "x") == 2
    # Within a millionth of a tick of whole: a rounding error, not a fraction.
    assert _whole_ticks(1e-6, 1e-3, "x") == 0
    with pytest.raises(
        PlantConfigError, match=r"^actuation\.delay_ms=2\.5 ms is not a whole number of 1 ms ticks$"
    ):
        _whole_ticks(2.5, 1e-3, "actuation.delay_ms")


def test_the_models_refuse_bad_levels_naming_the_key():
    with pytest.raises(
        PlantConfigError, match=r"^sensing\.counts_per_rev=0 must be an integer > 0$"
    ):
        Sensing(counts_per_rev=0)
    with pytest.raises(PlantConfigError, match=r"sensing\.counts_per_rev=2\.5"):
        Sensing(counts_per_rev=2.5)
    with pytest.raises(
        PlantConfigError, match=r"^sensing\.velocity='model': expected one of state, difference$"
    ):
        Sensing(velocity="model")
    with pytest.raises(PlantConfigError, match=r"^sensing\.velocity_cutoff_hz=0\.0 must be > 0$"):
        Sensing(velocity_cutoff_hz=0.0)
    with pytest.raises(PlantConfigError, match=r"^sensing\.angle_noise_deg=-1\.0 must be >= 0$"):
        Sensing(angle_noise_deg=-1.0)
    with pytest.raises(PlantConfigError, match=r"^actuation\.bandwidth_hz=0\.0 must be > 0$"):
        Actuation(bandwidth_hz=0.0)
    with pytest.raises(PlantConfigError, match=r"^actuation\.delay_ms=-1\.0 must be >= 0$"):
        Actuation(delay_ms=-1.0)
    with pytest.raises(
        PlantConfigError, match=r"^human\.assist_fraction=1\.5 must be in \[0, 1\]$"
    ):
        HumanAssist(assist_fraction=1.5)
    with pytest.raises(PlantConfigError, match=r"^human\.delay_ms=-5\.0 must be >= 0$"):
        HumanAssist(delay_ms=-5.0)


def test_ideal_and_passive_levels():
    assert Sensing().ideal and Sensing(counts_per_rev=4096, seed=3).ideal is False
    assert Sensing(velocity="difference").ideal is False
    assert Sensing(angle_noise_deg=0.1).ideal is False
    assert Sensing(velocity_noise_deg_s=0.1).ideal is False
    assert Sensing(velocity_cutoff_hz=10.0, seed=5).ideal  # a cutoff alone changes nothing
    assert Actuation().ideal and not Actuation(delay_ms=1.0).ideal
    assert not Actuation(bandwidth_hz=30.0).ideal
    assert HumanAssist().passive and not HumanAssist(assist_fraction=0.2).passive
    assert HumanAssist(delay_ms=100.0).passive


def test_the_models_from_their_config_nodes():
    assert Sensing.from_config(None) == Sensing()
    node = {"counts_per_rev": 4096, "velocity": "difference", "velocity_cutoff_hz": 40,
            "angle_noise_deg": 0.05, "velocity_noise_deg_s": 0.5, "seed": "7"}  # fmt: skip
    sensing = Sensing.from_config(node)
    assert sensing == Sensing(4096, "difference", 40.0, 0.05, 0.5, 7)
    assert isinstance(sensing.velocity_cutoff_hz, float) and sensing.seed == 7
    assert Actuation.from_config(None) == Actuation()
    assert Actuation.from_config({"delay_ms": 2, "bandwidth_hz": None}) == Actuation(2.0, None)
    assert HumanAssist.from_config(None) == HumanAssist()
    assert HumanAssist.from_config({"assist_fraction": 0.3, "delay_ms": 50}) == HumanAssist(
        0.3, 50.0
    )


def test_the_human_servo_gains_from_the_plant(plant_cfg):
    gains = _human_servo_gains(plant_cfg)
    # Lumbar, then the shoulders and the elbows (HUMAN_HINGES' order).
    assert gains[0].tolist() == [300.0, 35.0]
    assert gains[1].tolist() == [15.0, 2.3] and gains[2].tolist() == [15.0, 2.3]
    assert gains[3].tolist() == [16.0, 2.4] and gains[4].tolist() == [16.0, 2.4]
    bad = {**plant_cfg, "trunk_servo": {"stiffness_nm_per_rad": -1.0, "damping_nms_per_rad": 1.0}}
    with pytest.raises(
        PlantConfigError,
        match=r"^plant\.trunk_servo\.stiffness_nm_per_rad must be >= 0, got -1\.0$",
    ):
        _human_servo_gains(bad)
    missing = {k: v for k, v in plant_cfg.items() if k != "arm_servo"}
    with pytest.raises(PlantConfigError, match=r"^plant\.arm_servo\.shoulder is missing$"):
        _human_servo_gains(missing)


# ---------------------------------------------------------------------------- divergence


def _held_then_jumping(physics, jump_rad, jump_tick=25, duration_s=0.05):
    """A reference at the seated posture that jumps by ``jump_rad`` (one value for every
    joint, or one per joint) at ``jump_tick``: the plant cannot follow a jump within a few
    ticks."""
    physics.reset_to_keyframe("seated")
    q = np.array(physics.data.qpos[physics.qpos_index[0]])
    trunk = float(physics.data.qpos[physics.trunk_qpos_index])
    reference = constant_reference(q, duration_s=duration_s, trunk_rad=trunk)
    reference.q[jump_tick:] += jump_rad
    return reference


def test_the_run_diverges_at_the_first_check_past_the_bound(physics):
    # Checked every 10 ticks on the true state: the jump at tick 25 (twice the bound)
    # is seen at tick 30, not before; within the bound the run goes on to its end.
    bound = np.deg2rad(1.0)
    reference = _held_then_jumping(physics, 2 * bound)
    run = simulate(physics, JointPD(), reference, error_bound_rad=bound)
    assert run.diverged and run.diverged_time_s == pytest.approx(0.030, abs=1e-12)
    assert len(run.t) == 31
    calm = _held_then_jumping(physics, 0.5 * bound)
    run = simulate(physics, JointPD(), calm, error_bound_rad=bound)
    assert not run.diverged and run.diverged_time_s is None and len(run.t) == len(calm)


# ---------------------------------------------------------------------------- a whole tick


STEP_RAD = np.deg2rad([3.0, -2.0, 1.5])
"""A step of the hip, knee and ankle references that the whole-tick runs follow."""


class RecordingPD(JointPD):
    """The joint PD, keeping the state and the torque of every call."""

    def __init__(self):
        super().__init__(kp=800.0, kd=40.0)
        self.calls = []

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        tau = super().torque(time_s, q, qd, q_ref, qd_ref, qdd_ref)
        self.calls.append((np.array(q), np.array(qd), np.array(tau)))
        return tau


def test_a_run_of_ideal_models_is_mujocos_own_step_with_the_controllers_torque(physics):
    # Ideal sensing and actuation, a passive human: the controller sees the true joint
    # state, its torque is the exoskeleton's actuator force, and the logged run is what
    # MuJoCo's mj_step makes of the logged forces and the disturbance's window from the
    # same start, bit for bit.
    reference = _held_then_jumping(physics, STEP_RAD, jump_tick=5, duration_s=0.03)
    controller = RecordingPD()
    knee_push = Disturbance("knee", 2.0, 0.010, 0.010)  # ticks 10-19, both legs
    run = simulate(physics, controller, reference, knee_push, error_bound_rad=1.0)
    n = len(run.t)
    assert not run.diverged and n == len(reference) and len(controller.calls) == n - 1
    qpos, qvel = run.qpos, run.qvel
    for k, (q_seen, qd_seen, tau) in enumerate(controller.calls):
        assert np.array_equal(q_seen, qpos[k][physics.qpos_index])
        assert np.array_equal(qd_seen, qvel[k][physics.dof_index])
        assert np.array_equal(run.torque[k + 1], tau)  # the force of the tick k -> k + 1
    forces = np.column_stack([run.torque.reshape(n, 6), run.trunk_torque, run.arm_torque])
    physics.reset_to_keyframe("seated")
    m, d = physics.model.ptr, physics.data.ptr
    knees = physics.dof_index[:, 1]
    for k in range(1, n):
        d.ctrl[:] = forces[k]
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[knees] = 2.0 if 10 <= k - 1 < 20 else 0.0  # over tick k - 1 -> k
        mujoco.mj_step(m, d)
        assert np.array_equal(d.qpos, qpos[k]) and np.array_equal(d.qvel, qvel[k])
    assert np.abs(qpos[-1] - qpos[0]).max() > 1e-4  # the body moved: a test of something
    # Unrecorded (the study's and the training's runs), the same run ends in the same state.
    physics.reset_to_keyframe("seated")
    loop = ClosedLoop(physics, RecordingPD(), reference, knee_push, record=False)
    loop.run(n - 1)
    assert np.array_equal(physics.data.qpos, qpos[-1])


class ResettingPD(JointPD):
    """The joint PD that, at its ``at``-th call, counts a MuJoCo bad-acceleration reset on
    the plant's warning counter, as ``mj_checkAcc`` does when it resets the state."""

    def __init__(self, data, at):
        super().__init__()
        self.warning, self.at, self.calls = data.warning[mujoco.mjtWarning.mjWARN_BADQACC], at, 0

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        self.calls += 1
        if self.calls == self.at:
            self.warning.number += 1
        return super().torque(time_s, q, qd, q_ref, qd_ref, qdd_ref)


def test_a_mujoco_reset_ends_the_run_as_diverged_at_the_next_check(physics):
    reference = _held_then_jumping(physics, 0.0)  # held: within any bound
    run = simulate(physics, ResettingPD(physics.data, at=14), reference, error_bound_rad=1.0)
    assert run.diverged and run.diverged_time_s == pytest.approx(0.020, abs=1e-12)
    run = simulate(physics, ResettingPD(physics.data, at=10**6), reference, error_bound_rad=1.0)
    assert not run.diverged


def test_a_run_through_an_encoder_and_a_delay_sees_the_quantum_and_acts_late(physics):
    # An encoder of 4096 counts a turn and a 2 ms delay through the whole tick: the
    # controller sees whole counts within half a count of the true angle, and the torque
    # over tick k is its command of tick k - 2 (none before).
    physics.sensing = Sensing(counts_per_rev=4096)
    physics.actuation = Actuation(delay_ms=2.0)
    reference = _held_then_jumping(physics, STEP_RAD, jump_tick=5, duration_s=0.03)
    controller = RecordingPD()
    run = simulate(physics, controller, reference, error_bound_rad=1.0)
    quantum = 2 * math.pi / 4096
    assert not run.diverged and len(controller.calls) == len(run.t) - 1
    for k, (q_seen, _, _) in enumerate(controller.calls):
        q_true = run.qpos[k][physics.qpos_index]
        counts = q_seen / quantum
        assert np.allclose(counts, np.round(counts), atol=1e-9)
        assert np.all(np.abs(q_seen - q_true) <= quantum / 2 + 1e-12)
        late = np.zeros((2, 3)) if k < 2 else controller.calls[k - 2][2]
        assert np.allclose(run.torque[k + 1], late, rtol=0, atol=1e-12)
    assert np.abs(controller.calls[-1][2]).max() > 1.0  # it commanded something


def test_the_smallest_valid_levels_are_accepted(plant_cfg):
    assert Sensing(counts_per_rev=1).counts_per_rev == 1
    soft = {**plant_cfg, "trunk_servo": {"stiffness_nm_per_rad": 0.5, "damping_nms_per_rad": 0.0}}
    assert _human_servo_gains(soft)[0].tolist() == [0.5, 0.0]
