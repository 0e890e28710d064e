"""runs.subject.Plants: a compiled plant reused across runs gives the runs a fresh plant
gives, bit for bit; it is compiled again when what it is built from changes."""

import numpy as np
from omegaconf import OmegaConf

from sts_repro.runs.controller import disturbance_from_config, run_controller
from sts_repro.runs.subject import Plants, build_reference, value_overrides

from .conftest import compose_config


def _setup():
    cfg = compose_config("uncertainty", "evaluation.duration_s=0.3")
    reference = build_reference(cfg)[0].head(0.3)
    return cfg, reference, reference.seated_posture_deg()


def test_a_reused_plant_runs_as_a_fresh_one():
    cfg, reference, seated = _setup()
    plants = Plants()
    controller = cfg.controllers.smc
    # a first run on the plant (a disturbed one, with a delayed actuator), then the
    # nominal loop on the same compiled plant and on a fresh one
    level = [
        "disturbance.joint=hip",
        "disturbance.magnitude_nm=50",
        "disturbance.start_s=0.1",
        "disturbance.duration_s=0.1",
        "actuation.delay_ms=5.0",
    ]
    with value_overrides(cfg, level):
        first = plants.get(cfg, seated)
        run_controller(cfg, controller, reference, disturbance_from_config(cfg.disturbance), first)
    reused = plants.get(cfg, seated)
    assert reused is first and reused.actuation.delay_ms == 0.0
    (again,) = run_controller(cfg, controller, reference, None, reused)
    (fresh,) = run_controller(cfg, controller, reference, None)
    for name in ("t", "q", "torque", "qpos", "qvel"):
        assert np.array_equal(getattr(again, name), getattr(fresh, name)), name


def test_a_plant_is_compiled_again_when_its_mjcf_changes():
    cfg, _, seated = _setup()
    plants = Plants(kept=1)
    nominal = plants.get(cfg, seated)
    with value_overrides(cfg, ["friction.coulomb_nm.hip=2.0"]):
        rubbing = plants.get(cfg, seated)
        assert rubbing is not nominal and plants.get(cfg, seated) is rubbing
    assert plants.get(cfg, seated) is not nominal  # kept=1: the nominal one was dropped
    with value_overrides(cfg, ["human.assist_fraction=0.25"]):
        assert OmegaConf.select(cfg, "human.assist_fraction") == 0.25
        helped = plants.get(cfg, seated)
    assert helped.human.assist_fraction == 0.25
