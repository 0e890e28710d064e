"""Bring your own controller: any importable class that implements the protocol is built
from its config, a class that breaks it is refused in one line, and the examples'
model terms come from the nominal model, never the plant."""

from __future__ import annotations

import textwrap

import mujoco
import numpy as np
import pytest
from omegaconf import OmegaConf

from sts_repro.controllers import ControllerConfigError, build_controller
from sts_repro.evaluation.rollout import simulate
from sts_repro.task import SitToStandPhysics

from .conftest import ROOT, compose_config, constant_reference

EXAMPLES = ROOT / "examples"

USER_MODULE = '''
import numpy as np


class HoldPD:
    """A user's PD, built by Hydra's instantiate from its config's keys."""

    def __init__(self, name, kp_nm_per_rad, kd_nms_per_rad):
        self.name = name
        self.kp, self.kd = kp_nm_per_rad, kd_nms_per_rad
        self.calls = 0

    def reset(self):
        self.calls = 0

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        self.calls += 1
        return self.kp * (q_ref - q) + self.kd * (qd_ref - qd)


class NoTorque:
    def __init__(self, name):
        self.name = name

    def reset(self):
        pass


class NoReset:
    def __init__(self, name):
        self.name = name

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        return np.zeros((2, 3))


class Nameless:
    def __init__(self, name):
        pass

    def reset(self):
        pass

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        return np.zeros((2, 3))


class OneSide:
    def __init__(self, name):
        self.name = name

    def reset(self):
        pass

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        return np.zeros(3)


class NotFinite:
    def __init__(self, name):
        self.name = name

    def reset(self):
        pass

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        return np.full((2, 3), np.nan)
'''


@pytest.fixture()
def user_module(tmp_path, monkeypatch):
    """``user_ctrl``, a module written outside the package, importable from tmp_path."""
    (tmp_path / "user_ctrl.py").write_text(textwrap.dedent(USER_MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    return "user_ctrl"


def test_a_class_in_a_user_module_runs_the_closed_loop(user_module, physics):
    cfg = {"_target_": "user_ctrl.HoldPD", "name": "hold", "kp_nm_per_rad": 3000.0}
    cfg["kd_nms_per_rad"] = 100.0
    controller = build_controller(OmegaConf.create(cfg), physics)
    assert type(controller).__module__ == "user_ctrl" and controller.calls == 0  # reset
    physics.reset_to_keyframe("seated")
    seated, trunk = physics.joint_angles()[0].copy(), physics.trunk_angle()
    rollout = simulate(physics, controller, constant_reference(seated, 0.2, trunk_rad=trunk))
    assert rollout.controller == "hold" and not rollout.diverged
    assert controller.calls == 200  # one per 1 kHz tick
    assert np.isfinite(rollout.torque).all() and np.abs(rollout.torque[1:]).max() > 1.0


@pytest.mark.parametrize(
    ("cls", "needle"),
    [
        ("NoTorque", "class NoTorque has no torque() method"),
        ("NoReset", "class NoReset has no reset() method"),
        ("Nameless", "class Nameless has no name"),
        (
            "OneSide",
            "class OneSide: torque() returned shape (3,) on the first tick, expected (2, 3)",
        ),
        ("NotFinite", "class NotFinite: torque() returned a non-finite value on the first tick"),
        ("Missing", "controller._target_='user_ctrl.Missing': "),
    ],
)
def test_a_class_that_breaks_the_protocol_is_refused_in_one_line(user_module, physics, cls, needle):
    cfg = OmegaConf.create({"_target_": f"user_ctrl.{cls}", "name": "x"})
    with pytest.raises(ControllerConfigError) as error:
        build_controller(cfg, physics)
    message = str(error.value)
    assert needle in message and "\n" not in message
    assert message.startswith(f"controller._target_='user_ctrl.{cls}'")


def test_a_constructor_argument_the_class_lacks_is_one_line_naming_it(user_module, physics):
    cfg = OmegaConf.create({"_target_": "user_ctrl.HoldPD", "name": "x", "kp": 1.0})
    with pytest.raises(ControllerConfigError, match="user_ctrl.HoldPD.*kp") as error:
        build_controller(cfg, physics)
    assert "\n" not in str(error.value)


def example_config(name: str, *overrides: str):
    """The ``controllers.<name>`` node of the evaluate config with the example's config
    file found through ``hydra.searchpath``, as a user composes it."""
    cfg = compose_config(
        "evaluate",
        f"hydra.searchpath=[file://{EXAMPLES / 'conf'}]",
        f"+controller@controllers.{name}={name}",
        *overrides,
    )
    return cfg, cfg.controllers[name]


def nominal_plant(*overrides: str):
    cfg, node = example_config("pd_gravity", *overrides)
    plant = SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated, cfg)
    return plant, node


def bias_at_rest(physics: SitToStandPhysics, q: np.ndarray) -> np.ndarray:
    """Each leg's share of MuJoCo's ``qfrc_bias`` of ``physics``'s model at ``q`` (both
    legs), zero velocity, on fresh data (the plant's human joints at their posture)."""
    data = mujoco.MjData(physics.model.ptr)
    source = physics.measured_plant if physics.measured_plant is not None else physics
    data.qpos[:] = source.data.qpos
    data.qpos[physics.qpos_index] = q
    mujoco.mj_forward(physics.model.ptr, data)
    bias = data.qfrc_bias
    return 0.5 * (bias[physics.dof_index[0]] + bias[physics.dof_index[1]])


def test_gravity_term_is_the_nominal_models_bias_at_rest(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    plant, node = nominal_plant("plant.subject.mass_kg=95")
    controller = build_controller(node, plant)
    assert controller.name == "pd_gravity"
    model = plant.controller_model  # the nominal subject: 75 kg
    assert model is not None and model is not plant
    q = np.deg2rad([[60.0, 70.0, 10.0], [62.0, 68.0, 11.0]])
    gravity = controller.dynamics.gravity_nm(q)
    np.testing.assert_allclose(gravity, bias_at_rest(model, q), rtol=0, atol=1e-9)
    # The plant (95 kg) needs more: the law uses the designer's model, not the plant.
    plants = bias_at_rest(plant, q)
    assert np.abs(plants - gravity).max() > 1.0
    # At zero error and velocity the command is the gravity term alone.
    rest = np.zeros((2, 3))
    command = controller.torque(0.0, q, rest, q[0], np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(command[0], gravity, atol=1e-9)


def test_impedance_feedforward_is_the_nominal_models_inverse_dynamics(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    cfg, node = example_config("impedance", "plant.subject.mass_kg=95")
    plant = SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated, cfg)
    controller = build_controller(node, plant)
    model = plant.controller_model
    q_ref, qd_ref, qdd_ref = np.deg2rad([40.0, 50.0, 8.0]), np.full(3, 0.5), np.full(3, -1.0)
    data = mujoco.MjData(model.model.ptr)
    data.qpos[:] = plant.data.qpos
    data.qpos[model.qpos_index] = q_ref
    data.qvel[model.dof_index] = qd_ref
    qacc = np.zeros(model.model.nv)
    qacc[model.dof_index] = qdd_ref
    mujoco.mj_forward(model.model.ptr, data)
    needed = np.zeros(model.model.nv)
    mujoco.mj_mulM(model.model.ptr, data, needed, qacc)  # M(q) qdd, then + c + g
    needed += data.qfrc_bias
    expected = 0.5 * (needed[model.dof_index[0]] + needed[model.dof_index[1]])
    at_ref = np.tile(q_ref, (2, 1))
    command = controller.torque(0.0, at_ref, np.tile(qd_ref, (2, 1)), q_ref, qd_ref, qdd_ref)
    np.testing.assert_allclose(command[0], expected, rtol=0, atol=1e-6)


def test_a_paper_controllers_class_replaced_on_the_command_line(user_module, tmp_path):
    # The override route: `controller=pid controller._target_=... controller.name=...`; a
    # subclass of PID reads pid's keys through PID.from_config.
    (tmp_path / "my_pid.py").write_text(
        "from sts_repro.controllers.pid import PID\n\n\nclass MyPID(PID):\n    pass\n"
    )
    cfg = compose_config(
        "evaluate", "controller=pid", "controller._target_=my_pid.MyPID", "controller.name=mine"
    )
    plant = SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated, cfg)
    controller = build_controller(cfg.controller, plant)
    assert type(controller).__name__ == "MyPID" and controller.name == "mine"
