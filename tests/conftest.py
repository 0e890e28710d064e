import os
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from pipelines._stage import register_config_schemas

os.environ.setdefault("MUJOCO_GL", "egl")

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
SHARED_DATA = ROOT.parent / "shared" / "data" / "opensim"


@pytest.fixture(scope="session", autouse=True)
def config_schemas():
    """The config files extend the schemas the entry points register; so do the tests."""
    register_config_schemas()


def compose_config(name: str, *overrides: str):
    """The primary config ``conf/<name>.yaml``, composed by Hydra as an entry point does."""
    register_config_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name=name, overrides=list(overrides))


def controller_config(name: str, *overrides: str):
    """The ``controller`` node of ``conf/controller/<name>.yaml``, typed by its schema."""
    return compose_config("evaluate", f"controller={name}", *overrides).controller


@pytest.fixture(scope="session")
def plant_cfg():
    return compose_config("evaluate").plant


@pytest.fixture()
def physics(plant_cfg):
    """The plant seated at the synthetic generator's start (the default reference's)."""
    from sts_repro.task import SitToStandPhysics

    return SitToStandPhysics.from_config(plant_cfg, plant_cfg.postures_deg.seated)


class JointPD:
    """A stiff joint-space PD used by the plant tests to hold or move the body."""

    name = "joint_pd"

    def __init__(self, kp=3000.0, kd=100.0):
        self.kp, self.kd = kp, kd

    def reset(self):
        pass

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        return self.kp * (q_ref - q) + self.kd * (qd_ref - qd)


@pytest.fixture()
def joint_pd():
    return JointPD()


def constant_reference(q3, duration_s=2.0, dt_s=0.001, trunk_rad=0.0):
    """A reference holding ``q3`` (rad) and the trunk at ``trunk_rad``."""
    from sts_repro.reference.trajectory import Reference

    n = round(duration_s / dt_s) + 1
    t = np.arange(n) * dt_s
    q = np.tile(np.asarray(q3, dtype=float), (n, 1))
    zero = np.zeros((n, 3))
    return Reference(
        t, q, zero, zero, np.zeros(n, dtype=int), np.full(n, trunk_rad), zero[:, 0], zero[:, 0]
    )


@pytest.fixture()
def one_torch_thread():
    """Run a test with one torch thread (restored after it)."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


POPULATION = {
    "size": 30,
    "seed": 7,
    "log_height_mean": 0.516,
    "log_height_sd": 0.059,
    "log_mass_mean": 4.396,
    "log_mass_sd": 0.262,
    "log_correlation": 0.46,
}
"""A planted adult population (conf/population/nhanes.yaml's moments, another seed) for
the population's tests."""
