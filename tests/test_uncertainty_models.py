"""The uncertainty models of the plant, each on a small case: the controllers' own model,
joint friction, sensing, actuation and a helping human (``sts_repro.task``), and their
bad levels (one line naming the key, no artifact)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sts_repro.controllers import build_controller
from sts_repro.controllers.lqr import design_inertia
from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.model.builder import build_model
from sts_repro.reference.trajectory import Reference
from sts_repro.task import ClosedLoop, Disturbance, SitToStandPhysics
from sts_repro.task.tick import _gather_sensed_state_and_hold_human

from .conftest import JointPD, compose_config
from .test_bad_input import artifacts, evaluate_fails  # noqa: F401 - the module's fixture

DT = 0.001


def stage_config(*overrides: str):
    return compose_config("evaluate", *overrides)


def plant_of(cfg) -> SitToStandPhysics:
    """The plant of a composed evaluate config, seated at the synthetic start."""
    return SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated, cfg)


def moving_reference(physics: SitToStandPhysics, duration_s: float = 0.3) -> Reference:
    """A smooth 0.3 s move from the seated keyframe (both legs), the trunk held."""
    physics.reset_to_keyframe("seated")
    n = round(duration_s / DT) + 1
    t = np.arange(n) * DT
    start = physics.joint_angles()[0].copy()
    blend = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    q = start + np.deg2rad([4.0, -3.0, 2.0]) * blend[:, None]
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    trunk = np.full(n, physics.trunk_angle())
    zero = np.zeros(n)
    return Reference(t, q, qd, qdd, np.zeros(n, dtype=int), trunk, zero, zero)


class Recorder(JointPD):
    """A joint PD that keeps what it saw and what it commanded, every tick."""

    def __init__(self, command=None):
        super().__init__()
        self.command = command
        self.seen_q, self.seen_qd, self.commands = [], [], []

    def reset(self):
        self.seen_q, self.seen_qd, self.commands = [], [], []

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        self.seen_q.append(q.copy())
        self.seen_qd.append(qd.copy())
        if self.command is None:
            u = super().torque(time_s, q, qd, q_ref, qd_ref, qdd_ref)
        else:
            u = self.command(time_s) * np.ones((2, 3))
        self.commands.append(np.array(u, dtype=float))
        return u


def run_loop(physics, controller, reference) -> ClosedLoop:
    physics.reset_to_keyframe("seated")
    loop = ClosedLoop(physics, controller, reference)
    physics.closed_loop = loop
    while not loop.done:
        physics.step(100)
    assert not loop.diverged
    return loop


# -- the controllers' model -------------------------------------------------------------


def set_moving_state(physics: SitToStandPhysics) -> tuple[np.ndarray, np.ndarray]:
    physics.set_posture(np.deg2rad([50.0, 60.0, 12.0]), np.deg2rad(10.0))
    physics.data.qvel[physics.dof_index] = np.array([0.4, -0.3, 0.2])
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    return physics.joint_angles(), physics.joint_velocities()


def test_the_controller_model_is_the_nominal_subject_not_the_plant():
    cfg = stage_config("plant.subject.mass_kg=95")
    plant = plant_of(cfg)
    smc = build_controller(cfg.controllers.smc, plant)
    assert smc.physics is plant.controller_model and smc.physics is not plant
    assert float(smc.physics.model.body_subtreemass[0]) == pytest.approx(75.0)
    assert float(plant.model.body_subtreemass[0]) == pytest.approx(95.0)
    q, qd = set_moving_state(plant)
    model_m, model_b = smc.physics.model_dynamics(q, qd)
    plant_m, plant_b = plant.closed_loop_dynamics()
    # The heavier subject's inertia and gravity load exceed the nominal model's.
    assert np.all(np.diag(plant_m) > np.diag(model_m) + 0.05)
    assert np.abs(plant_b - model_b).max() > 5.0
    lqr = build_controller(cfg.controllers.lqr, plant)
    assert not np.allclose(lqr.design_inertia_kgm2, design_inertia(plant, "seated"))
    # The oracle reads the plant itself.
    oracle = build_controller(stage_config("controller=smc_oracle").controller, plant)
    assert oracle.physics is plant
    np.testing.assert_array_equal(oracle.physics.model_dynamics(q, qd)[0], plant_m)
    np.testing.assert_array_equal(oracle.physics.model_dynamics(q, qd)[1], plant_b)
    # So does every controller under controller_model=oracle.
    plant = plant_of(stage_config("plant.subject.mass_kg=95", "controller_model=oracle"))
    assert build_controller(cfg.controllers.smc, plant).physics is plant


def test_the_nominal_model_reads_the_measured_state():
    plant = plant_of(stage_config("plant.subject.mass_kg=95"))
    model = plant.controller_model
    q, qd = set_moving_state(plant)
    model.model_dynamics(q, qd)
    np.testing.assert_array_equal(model.data.qpos, plant.data.qpos)
    np.testing.assert_array_equal(model.data.qvel, plant.data.qvel)
    sensed = q + 0.01
    model.model_dynamics(sensed, qd)
    np.testing.assert_array_equal(model.joint_angles(), sensed)
    assert model.trunk_angle() == plant.trunk_angle()


def test_at_the_default_subject_the_nominal_model_is_the_plant():
    cfg = stage_config()
    plant = plant_of(cfg)
    # The same MJCF read at the true state: the plant stands in for its nominal model ...
    assert plant.controller_model is None
    # ... but not when the controllers see another state, or the plant has friction.
    assert plant_of(stage_config("sensing=encoder_4096")).controller_model is not None
    assert plant_of(stage_config("friction=geared")).controller_model is not None
    root = build_model(cfg.plant, cfg.plant.postures_deg.seated)
    nominal = SitToStandPhysics.nominal_model(root.to_xml_string(), cfg.plant, plant)
    q, qd = set_moving_state(plant)
    model_m, model_b = nominal.model_dynamics(q, qd)
    plant_m, plant_b = plant.closed_loop_dynamics()
    np.testing.assert_allclose(model_m, plant_m, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(model_b, plant_b, rtol=1e-12, atol=1e-9)
    # The same SMC run on the nominal model and on the plant (smc_oracle).
    reference = moving_reference(plant)
    plant.controller_model = nominal
    assert build_controller(cfg.controllers.smc, plant).physics is nominal
    runs = []
    for node in (cfg.controllers.smc, stage_config("controller=smc_oracle").controller):
        loop = run_loop(plant, build_controller(node, plant), reference)
        runs.append(loop.log()["torque"])
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-9)
    assert np.abs(runs[0]).max() > 1.0


# -- friction -----------------------------------------------------------------------------


FRICTION = (
    "friction.coulomb_nm.hip=2.0",
    "friction.coulomb_nm.knee=3.0",
    "friction.coulomb_nm.ankle=1.0",
    "friction.viscous_nms_per_rad.hip=4.0",
    "friction.viscous_nms_per_rad.knee=2.0",
    "friction.viscous_nms_per_rad.ankle=1.5",
)


def test_friction_is_in_the_passive_forces_and_the_constraint():
    coulomb, viscous = np.array([2.0, 3.0, 1.0]), np.array([4.0, 2.0, 1.5])
    plain, rough = plant_of(stage_config()), plant_of(stage_config(*FRICTION))
    base = float(stage_config().plant.joints.damping_nms_per_rad)
    for physics, extra, loss in ((plain, 0.0, 0.0), (rough, viscous, coulomb)):
        model, data = physics.model.ptr, physics.data.ptr
        physics.set_posture(np.deg2rad([50.0, 60.0, 12.0]), 0.0)
        qd = np.array([[0.5, -0.4, 0.3], [0.5, -0.4, 0.3]])
        data.qvel[physics.dof_index] = qd
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(
            data.qfrc_passive[physics.dof_index], -(base + extra) * qd, rtol=1e-12
        )
        rows = np.flatnonzero(data.efc_type == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
        if np.all(loss == 0):
            assert rows.size == 0
            continue
        dofs = data.efc_id[rows]
        assert sorted(dofs) == sorted(physics.dof_index.ravel())
        for row, dof in zip(rows, dofs, strict=True):
            joint = int(np.argwhere(physics.dof_index == dof)[0, 1])
            force = data.efc_force[row]
            # Dry friction opposes the motion and never exceeds its Coulomb level.
            assert abs(force) <= loss[joint] * (1 + 1e-9)
            assert np.sign(force) == -np.sign(data.qvel[dof])
            assert abs(force) > 0.5 * loss[joint]
    # The controllers' nominal model has no friction.
    model = rough.controller_model.model
    assert np.all(model.dof_frictionloss == 0)
    np.testing.assert_allclose(model.dof_damping[rough.dof_index], base)


# -- sensing ------------------------------------------------------------------------------


def test_quantisation_rounds_to_the_count():
    counts = 360  # one degree per count
    plant = plant_of(stage_config(f"sensing.counts_per_rev={counts}"))
    recorder = Recorder()
    loop = run_loop(plant, recorder, moving_reference(plant))
    seen = np.array(recorder.seen_q)
    true = loop.log()["q"][: len(seen)]
    quantum = 2 * np.pi / counts
    np.testing.assert_allclose(seen, quantum * np.floor(true / quantum + 0.5), atol=1e-12)
    assert np.abs(seen - true).max() > 0.2 * quantum  # the sensed angle is not the state
    assert np.abs(seen - true).max() <= 0.5 * quantum + 1e-12
    np.testing.assert_allclose(np.array(recorder.seen_qd), loop.log()["qd"][: len(seen)])


def sense_ramp(slope_rad_s: float, n: int, params: np.ndarray) -> np.ndarray:
    """The sensing kernel's velocity of every joint on the ramp ``q = 0.3 + slope t``."""
    qpos_index = np.arange(6).reshape(2, 3)
    qpos, qvel = np.zeros(8), np.zeros(8)
    human_index = np.array([[6, 6, 6]])
    state = np.empty((2, 2, 3))
    state[0], state[1] = np.nan, 0.0
    q_true, qd_true, q, qd = (np.empty((2, 3)) for _ in range(4))
    velocity = np.empty((n, 2, 3))
    for k in range(n):
        qpos[:6] = 0.3 + slope_rad_s * k * DT
        qvel[:6] = slope_rad_s
        _gather_sensed_state_and_hold_human(
            qpos,
            qvel,
            qpos_index,
            qpos_index,
            q_true,
            qd_true,
            np.zeros(8),
            human_index,
            np.zeros((1, 2)),
            np.zeros((n, 1, 2)),
            k,
            np.zeros(8),
            q,
            qd,
            params,
            state,
            np.zeros((0, 2, 2, 3)),
        )
        velocity[k] = qd
    return velocity


def test_the_difference_velocity_of_a_ramp_is_its_slope_after_the_filter_settles():
    cutoff_hz, slope = 20.0, 0.7
    alpha = -math.expm1(-2 * np.pi * cutoff_hz * DT)
    tau_ticks = 1 / (2 * np.pi * cutoff_hz * DT)  # 8 ticks
    velocity = sense_ramp(slope, 200, np.array([0.0, 1.0, alpha, DT]))
    assert velocity[0].max() == 0.0  # no earlier sample
    np.testing.assert_allclose(velocity[round(12 * tau_ticks) :], slope, rtol=1e-4)
    # Not settled after one time constant: the first-order response, 1 - exp(-t / tau).
    k = round(tau_ticks)
    np.testing.assert_allclose(velocity[k], slope * (1 - (1 - alpha) ** k), rtol=1e-9)
    # With a 4096-count encoder the filtered difference averages to the slope.
    coarse = sense_ramp(slope, 2000, np.array([2 * np.pi / 4096, 1.0, alpha, DT]))
    assert np.abs(coarse[200:].mean() - slope) < 0.01 * slope
    assert np.abs(coarse[200:] - slope).max() > 0.05 * slope  # the counts show


def test_noise_is_reproducible_from_its_seed():
    noise = ("sensing.angle_noise_deg=0.2", "sensing.velocity_noise_deg_s=5.0")
    seen = []
    for seed in (3, 3, 4):
        plant = plant_of(stage_config(*noise, f"sensing.seed={seed}"))
        recorder = Recorder()
        loop = run_loop(plant, recorder, moving_reference(plant))
        log = loop.log()
        errors = (
            np.array(recorder.seen_q) - log["q"][:-1],
            np.array(recorder.seen_qd) - log["qd"][:-1],
        )
        seen.append(errors)
    np.testing.assert_array_equal(seen[0][0], seen[1][0])
    np.testing.assert_array_equal(seen[0][1], seen[1][1])
    assert np.abs(seen[0][0] - seen[2][0]).max() > 1e-4
    assert np.std(seen[0][0]) == pytest.approx(np.deg2rad(0.2), rel=0.1)
    assert np.std(seen[0][1]) == pytest.approx(np.deg2rad(5.0), rel=0.1)


# -- actuation ----------------------------------------------------------------------------


def test_a_delay_of_k_ticks_shifts_the_applied_torque_by_k_ticks():
    ticks = 4
    plant = plant_of(stage_config(f"actuation.delay_ms={ticks}"))
    recorder = Recorder(command=lambda t: 20.0 * np.sin(40.0 * t) + 5.0)
    loop = run_loop(plant, recorder, moving_reference(plant, 0.1))
    commanded = np.array(recorder.commands)
    applied = loop.log()["torque"][1:]  # over tick k: row k
    np.testing.assert_array_equal(applied[:ticks], 0.0)
    np.testing.assert_allclose(applied[ticks:], commanded[:-ticks], rtol=0, atol=1e-12)
    assert np.abs(np.diff(commanded, axis=0)).max() > 0.1  # a command that moves


def test_the_bandwidth_step_response_has_its_time_constant():
    bandwidth_hz, step_nm = 10.0, 10.0
    plant = plant_of(stage_config(f"actuation.bandwidth_hz={bandwidth_hz}"))
    recorder = Recorder(command=lambda t: step_nm)
    loop = run_loop(plant, recorder, moving_reference(plant, 0.1))
    applied = loop.log()["torque"][1:, 0, 0]
    tau_s = 1 / (2 * np.pi * bandwidth_hz)
    elapsed = (np.arange(len(applied)) + 1) * DT
    np.testing.assert_allclose(applied, step_nm * (1 - np.exp(-elapsed / tau_s)), rtol=1e-9)
    crossing = elapsed[np.argmax(applied >= step_nm * (1 - np.exp(-1)))]
    assert abs(crossing - tau_s) <= DT


def test_the_disturbance_still_acts_on_the_command_path():
    # With a non-ideal actuation the disturbance goes through the command kernel's table.
    plant = plant_of(stage_config("actuation.delay_ms=1"))
    reference = moving_reference(plant, 0.1)
    disturbance = Disturbance("knee", 7.0, start_s=0.05, duration_s=0.03, sides=("right",))
    plant.reset_to_keyframe("seated")
    loop = ClosedLoop(plant, JointPD(), reference, disturbance)
    applied = plant.data.qfrc_applied
    right_knee = plant.dof_index[0, 1]
    loop.run(60)  # ticks 0-59: on from tick 50
    assert applied[right_knee] == 7.0
    assert np.count_nonzero(applied) == 1
    loop.run(30)  # to tick 89: off from tick 80
    assert np.count_nonzero(applied) == 0


# -- the helping human --------------------------------------------------------------------


def test_the_human_torque_is_the_fraction_of_the_delayed_inverse_dynamics_torque():
    fraction, delay_ticks = 0.3, 50
    plant = plant_of(
        stage_config(f"human.assist_fraction={fraction}", f"human.delay_ms={delay_ticks}")
    )
    reference = moving_reference(plant)
    loop = run_loop(plant, JointPD(), reference)
    required = loop.required_torque()
    ticks = np.maximum(np.arange(loop.n_ticks) - delay_ticks, 0)
    np.testing.assert_allclose(
        loop.human_torque, fraction * np.repeat(required[ticks, None], 2, axis=1), rtol=1e-12
    )
    # The required torque is the model's M a + b at the reference state (its trunk still).
    for k in (0, 150, 300):
        plant.set_posture(reference.q[k], reference.trunk_q[k])
        plant.data.qvel[plant.dof_index] = reference.qd[k]
        mujoco.mj_forward(plant.model.ptr, plant.data.ptr)
        inertia, bias = plant.closed_loop_dynamics()
        np.testing.assert_allclose(required[k], inertia @ reference.qdd[k] + bias, atol=1e-8)
    assert np.abs(required).max() > 10.0
    # It acted through qfrc_applied, not the exoskeleton's actuators.
    log = loop.log()
    np.testing.assert_allclose(log["human_torque"][1:], loop.human_torque, rtol=0, atol=0)
    np.testing.assert_allclose(
        plant.data.qfrc_applied[plant.dof_index], loop.human_torque[-1], atol=1e-12
    )
    assert not np.allclose(log["torque"], log["human_torque"])


# -- bad levels ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "override, expected",
    [
        ("actuation.delay_ms=-1", "actuation.delay_ms=-1.0 must be >= 0"),
        ("actuation.bandwidth_hz=0", "actuation.bandwidth_hz=0.0 must be > 0"),
        ("sensing.angle_noise_deg=-0.1", "sensing.angle_noise_deg=-0.1 must be >= 0"),
        ("sensing.velocity_noise_deg_s=-2", "sensing.velocity_noise_deg_s=-2.0 must be >= 0"),
        ("sensing.counts_per_rev=0", "sensing.counts_per_rev=0 must be an integer > 0"),
        ("sensing.counts_per_rev=-4096", "sensing.counts_per_rev=-4096 must be an integer > 0"),
        ("sensing.velocity=filtered", "sensing.velocity='filtered': expected one of"),
        ("sensing.velocity_cutoff_hz=-5", "sensing.velocity_cutoff_hz=-5.0 must be > 0"),
        ("human.assist_fraction=1.5", "human.assist_fraction=1.5 must be in [0, 1]"),
        ("human.assist_fraction=-0.1", "human.assist_fraction=-0.1 must be in [0, 1]"),
        ("human.delay_ms=-100", "human.delay_ms=-100.0 must be >= 0"),
        ("friction.coulomb_nm.knee=-1", "friction.coulomb_nm.knee=-1 must be >= 0"),
        ("friction.viscous_nms_per_rad.hip=-2", "friction.viscous_nms_per_rad.hip=-2 must be >= 0"),
        ("controller_model.source=guess", "controller_model.source='guess': expected one of"),
    ],
)
def test_bad_levels_name_their_key(override, expected):
    with pytest.raises(PlantConfigError) as error:
        plant_of(stage_config(override))
    assert expected in str(error.value)
    assert "\n" not in str(error.value)


def test_a_delay_that_is_not_whole_ticks_is_refused():
    plant = plant_of(stage_config("actuation.delay_ms=2.5"))
    with pytest.raises(PlantConfigError, match=r"actuation.delay_ms=2.5 ms is not a whole"):
        ClosedLoop(plant, JointPD(), moving_reference(plant, 0.05))


@pytest.mark.parametrize(
    "override, expected",
    [
        ("actuation.delay_ms=-1", "actuation.delay_ms=-1.0 must be >= 0"),
        ("sensing.counts_per_rev=0", "sensing.counts_per_rev=0 must be an integer > 0"),
        ("human.assist_fraction=2", "human.assist_fraction=2.0 must be in [0, 1]"),
    ],
)
def test_bad_levels_stop_the_evaluate_stage_in_one_line(capsys, artifacts, override, expected):  # noqa: F811
    evaluate_fails(capsys, artifacts, ["controller=pid", override], expected)


def test_the_replay_of_a_run_with_a_helping_human_reproduces_its_steps():
    # The centre of pressure replays each tick's state and inputs; with the person's torque
    # among the inputs, one MuJoCo step from a replayed tick lands on the run's next state.
    from sts_repro.controllers import build_controller
    from sts_repro.evaluation.rollout import replay_inputs, simulate

    cfg = stage_config("human.assist_fraction=0.5", "human.delay_ms=0", "controller=pid")
    plant = plant_of(cfg)
    reference = moving_reference(plant)
    rollout = simulate(plant, build_controller(cfg.controller, plant), reference)
    assert rollout.human_torque is not None and np.abs(rollout.human_torque).max() > 10.0
    model, data = plant.model.ptr, mujoco.MjData(plant.model.ptr)

    def step_error(ctrl, qfrc_applied) -> float:
        worst = 0.0
        for k in range(100, 290, 10):
            data.qpos[:], data.qvel[:] = rollout.qpos[k], rollout.qvel[k]
            data.ctrl[:], data.qfrc_applied[:] = ctrl[k + 1], qfrc_applied(k)
            mujoco.mj_step(model, data)
            worst = max(worst, np.abs(data.qvel - rollout.qvel[k + 1]).max())
        return worst

    ctrl, qfrc_applied = replay_inputs(plant, rollout)
    assert step_error(ctrl, qfrc_applied) < 1e-9  # rad/s (measured: 3e-17)
    rollout.human_torque = None  # the replay as it was: without the person
    assert step_error(*replay_inputs(plant, rollout)) > 5e-3  # measured: 0.015
