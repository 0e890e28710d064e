"""The compiled closed loop (``sts_repro.task.block``: the ticks of a run in one call)
against the per-tick Python path every other controller takes: the same run bit for bit,
under every uncertainty model at once, to the end and to a divergence."""

from __future__ import annotations

import numpy as np
import pytest

from sts_repro.controllers import build_controller
from sts_repro.controllers.pid import PID
from sts_repro.controllers.replay import Replay
from sts_repro.rl.env import agent_observation
from sts_repro.rl.policy import _agent_observation
from sts_repro.task import ClosedLoop, Disturbance
from sts_repro.task.block import compiled_block

from .test_uncertainty_models import moving_reference, plant_of, stage_config

EVERY_MODEL = (
    "sensing=encoder_1024",
    "sensing.velocity=difference",
    "sensing.velocity_cutoff_hz=50",
    "sensing.angle_noise_deg=0.1",
    "sensing.velocity_noise_deg_s=5.0",
    "actuation=delay_5ms",
    "actuation.bandwidth_hz=60",
    "human=assist_25",
    "friction=geared",
)
KNEE_PUSH = Disturbance("knee", 15.0, start_s=0.1, duration_s=0.1)


class ThroughPython:
    """One of the project's controllers behind a class of a user's own, which the closed
    loop cannot compile: its ``torque`` is called from Python every tick."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = inner.name

    def reset(self) -> None:
        self.inner.reset()

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        return self.inner.torque(time_s, q, qd, q_ref, qd_ref, qdd_ref)

    def __getattr__(self, name):  # record_estimate, estimate_record, ...
        return getattr(self.inner, name)


def run(name: str, through_python: bool, *overrides: str, bound_deg: float = 30.0):
    cfg = stage_config(*overrides)
    physics = plant_of(cfg)
    reference = moving_reference(physics)
    controller = build_controller(cfg.controllers[name], physics)
    if through_python:
        controller = ThroughPython(controller)
    if hasattr(controller, "record_estimate"):
        controller.record_estimate(len(reference))
    physics.reset_to_keyframe("seated")
    loop = ClosedLoop(physics, controller, reference, KNEE_PUSH, np.deg2rad(bound_deg))
    physics.closed_loop = loop
    while not loop.done:
        physics.step(20)
    return loop, controller


def assert_same_run(a: ClosedLoop, b: ClosedLoop) -> None:
    assert (a.tick, a.diverged, a.diverged_time_s) == (b.tick, b.diverged, b.diverged_time_s)
    log_a, log_b = a.log(), b.log()
    assert log_a.keys() == log_b.keys()
    for key in log_a:
        assert log_a[key].tobytes() == log_b[key].tobytes(), key
    assert a.last_torque.tobytes() == b.last_torque.tobytes()


@pytest.mark.parametrize("name", ["pid", "smc", "mfac"])
def test_the_compiled_run_is_the_per_tick_python_run(name):
    compiled, ours = run(name, False, *EVERY_MODEL)
    generic, theirs = run(name, True, *EVERY_MODEL)
    assert compiled._block is not None and generic._block is None
    assert not compiled.diverged and compiled.tick == compiled.n_ticks
    assert_same_run(compiled, generic)
    if name == "smc":  # with friction on the plant, the nominal model follows it
        assert ours.physics.measured_plant is not None
    if name == "mfac":
        for record_a, record_b in zip(
            ours.estimate_record(), theirs.estimate_record(), strict=True
        ):
            assert len(record_a) == compiled.n_ticks
            assert record_a.tobytes() == record_b.tobytes()


def test_both_paths_stop_at_the_same_divergence():
    compiled, _ = run("pid", False, "sensing=noisy", bound_deg=0.02)
    generic, _ = run("pid", True, "sensing=noisy", bound_deg=0.02)
    assert compiled.diverged and 0 < compiled.tick < compiled.n_ticks
    assert_same_run(compiled, generic)


def test_only_the_projects_own_classes_are_compiled(physics):
    cfg = stage_config()
    pid = build_controller(cfg.controllers.pid, physics)

    class TunedPID(PID):  # a user's subclass may change torque: called from Python
        pass

    tuned = TunedPID(pid.kp, pid.ki, pid.kd, pid.torque_limits_nm)
    assert compiled_block(pid) is not None
    assert compiled_block(tuned) is None and compiled_block(ThroughPython(pid)) is None


def test_a_replay_of_the_recorded_torques_is_the_same_run():
    # Ideal actuation: the recorded (applied) torques, commanded again, are applied again.
    models = ("sensing=noisy", "human=assist_25", "friction=geared")
    recorded, _ = run("lqr", False, *models)
    physics = plant_of(stage_config(*models))
    reference = moving_reference(physics)
    physics.reset_to_keyframe("seated")
    replay = Replay(recorded.log()["torque"])
    assert compiled_block(replay) is not None
    loop = ClosedLoop(physics, replay, reference, KNEE_PUSH)
    physics.closed_loop = loop
    physics.step(loop.n_ticks)
    assert loop.tick == loop.n_ticks
    assert loop.log()["qpos"].tobytes() == recorded.log()["qpos"].tobytes()


def test_a_torque_of_the_wrong_shape_is_refused_in_one_line(physics):
    class Flat:
        name = "flat"

        def reset(self) -> None:
            pass

        def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
            return np.zeros(3)

    reference = moving_reference(physics)
    physics.reset_to_keyframe("seated")
    loop = ClosedLoop(physics, Flat(), reference)
    physics.closed_loop = loop
    with pytest.raises(ValueError, match=r"controller 'flat' returned a torque of shape \(3,\)"):
        physics.step(1)


def test_the_schedulers_compiled_observation_is_the_training_envs_bit_for_bit():
    rng = np.random.default_rng(7)
    for dtype in (np.float32, np.float64):
        for _ in range(200):
            obs = {
                "joint_angles": rng.normal(size=(2, 3)),
                "joint_velocities": 3.0 * rng.normal(size=(2, 3)),
                "reference_angles": rng.normal(size=3),
                "reference_velocities": 3.0 * rng.normal(size=3),
                "torque": 50.0 * rng.normal(size=(2, 3)),
                "phase_fraction": np.array([rng.uniform()]),
            }
            k1, scale = rng.uniform(1.0, 30.0, 3), rng.uniform(0.1, 100.0, 6).astype(dtype)
            expected = agent_observation(obs, k1, scale)
            compiled = _agent_observation(
                obs["joint_angles"],
                obs["joint_velocities"],
                obs["reference_angles"],
                obs["reference_velocities"],
                obs["torque"],
                float(obs["phase_fraction"][0]),
                k1,
                scale,
                np.empty((3, 6), dtype=np.float32),
            )
            assert compiled.dtype == np.float32
            assert compiled.tobytes() == expected.tobytes()
