"""Controllers on the MuJoCo plant, over the default (10 s synthetic) reference.

Each closed-loop run takes well under a second of wall time.
"""

from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf

from sts_repro.controllers import build_controller
from sts_repro.evaluation.rollout import simulate
from sts_repro.runs.subject import build_reference
from sts_repro.task import SitToStandPhysics

from .conftest import compose_config, controller_config

ERROR_BOUND_RAD = np.deg2rad(30.0)


@pytest.fixture(scope="module")
def stage_cfg():
    return compose_config("reference")


@pytest.fixture(scope="module")
def reference(stage_cfg):
    ref, _ = build_reference(stage_cfg)
    return ref


def rollout(stage_cfg, reference, name, **overrides):
    cfg = controller_config(name)
    for key, value in overrides.items():
        OmegaConf.update(cfg, key, value)
    physics = SitToStandPhysics.from_config(stage_cfg.plant, reference.seated_posture_deg())
    controller = build_controller(cfg, physics)
    return simulate(physics, controller, reference, error_bound_rad=ERROR_BOUND_RAD)


def rmse_deg(run):
    return np.rad2deg(np.sqrt(np.mean(run.error**2, axis=0)))  # (2, 3)


def test_lqr_closed_loop_is_stable_on_the_plant(stage_cfg, reference):
    run = rollout(stage_cfg, reference, "lqr")
    assert not run.diverged
    assert len(run.t) == len(reference)
    assert np.all(np.isfinite(run.q))
    # 1.5 times the measured: RMSE 0.070 deg at worst (left ankle), peak error 0.153 deg.
    assert rmse_deg(run).max() < 0.105
    assert np.rad2deg(np.abs(run.error)).max() < 0.23
    # The same weights on errors in radians are 57 times softer and do not hold the body
    # (measured: the error passes the 30 deg bound at 6.05 s).
    soft = rollout(stage_cfg, reference, "lqr", error_unit="rad")
    assert soft.diverged and soft.diverged_time_s < reference.duration_s


def test_rbf_mfac_derived_sign_tracks_on_the_plant(stage_cfg, reference):
    run = rollout(stage_cfg, reference, "rbf_mfac")
    assert not run.diverged
    assert len(run.t) == len(reference)
    # 1.5 times the measured: RMSE 0.094 deg at worst (left knee), peak error 0.240 deg.
    assert rmse_deg(run).max() < 0.14
    assert np.rad2deg(np.abs(run.error)).max() < 0.36


@pytest.mark.parametrize("name", ["rbf_mfac", "mfac"])
def test_rbf_mfac_printed_sign_tracks_far_worse_on_the_plant(stage_cfg, reference, name):
    # The paper's printed +k1 de1 (Eq. 20) in place of the derived -k1 de1: the erratum.
    # On the default rise its peak error is 9 (mfac) to 40 (rbf_mfac) times the derived
    # law's (3.9 and 9.6 deg against 0.45 and 0.24); it stays inside the 30 deg bound.
    derived = rollout(stage_cfg, reference, name)
    printed = rollout(stage_cfg, reference, name, printed_sign=True)
    peak = lambda run: np.rad2deg(np.abs(run.error)).max()  # noqa: E731
    assert printed.diverged or peak(printed) > 5.0 * peak(derived)
