"""A controller config run in closed loop on a plant and a reference: what the evaluation,
sweep and uncertainty stages (and ``make units``) run.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from sts_repro.controllers import build_controller
from sts_repro.evaluation.rollout import Rollout, simulate
from sts_repro.reference.trajectory import Reference
from sts_repro.rl.policy import load_gain_scheduler
from sts_repro.task import Disturbance, SitToStandPhysics


def disturbance_from_config(node: Mapping) -> Disturbance | None:
    """``None`` when ``node.joint`` is null, else the :class:`Disturbance` of the
    ``disturbance`` node (:class:`sts_repro.config.DisturbanceConfig`)."""
    if node["joint"] is None:
        return None
    return Disturbance(
        joint=node["joint"],
        magnitude_nm=node["magnitude_nm"],
        start_s=node["start_s"],
        duration_s=node["duration_s"],
        sides=tuple(node["sides"]),
    )


def run_controller(
    cfg: DictConfig,
    controller_cfg: DictConfig,
    reference: Reference,
    disturbance: Disturbance | None = None,
    physics: SitToStandPhysics | None = None,
) -> list[Rollout]:
    """Closed-loop rollouts of one controller config: one run, or one per trained seed
    when the config has a ``scheduler`` (the proposed RBF-MFAC + TD3); on ``physics``
    when given (the plant of ``cfg``, seated at the reference's start), else on the plant
    compiled from ``cfg``."""
    if physics is None:
        physics = SitToStandPhysics.from_config(cfg.plant, reference.seated_posture_deg(), cfg)
    error_bound = np.deg2rad(float(cfg.evaluation.error_bound_deg))
    step = float(cfg.evaluation.control_timestep_s)
    scheduler_cfg = controller_cfg.get("scheduler")
    if scheduler_cfg is None:
        controller = build_for_reference(controller_cfg, physics, reference)
        return [simulate(physics, controller, reference, disturbance, None, error_bound, step)]
    rollouts = []
    for seed in scheduler_cfg.seeds:
        controller = build_for_reference(controller_cfg, physics, reference)
        scheduler = load_gain_scheduler(scheduler_cfg, int(seed), controller_cfg)
        rollouts.append(
            simulate(
                physics,
                controller,
                reference,
                disturbance,
                scheduler,
                error_bound,
                step,
                seed=int(seed),
            )
        )
    return rollouts


def build_for_reference(controller_cfg: DictConfig, physics, reference: Reference):
    """:func:`build_controller`, with an RBF network placed along ``reference`` when its
    config asks for it (``rbf.along_reference``)."""
    controller = build_controller(controller_cfg, physics)
    if getattr(controller, "along_reference", False):
        controller.place_centres_along(reference.q, reference.qd)
    return controller


def missing_policies(controller_cfg: DictConfig) -> list[str]:
    """Policy files a scheduled controller needs that do not exist."""
    scheduler_cfg = controller_cfg.get("scheduler")
    if scheduler_cfg is None:
        return []
    paths = [
        Path(str(scheduler_cfg.policy_path).format(seed=int(seed))) for seed in scheduler_cfg.seeds
    ]
    return [str(p) for p in paths if not p.exists()]
