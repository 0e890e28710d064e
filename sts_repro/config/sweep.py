"""The sweep stage's primary config (``conf/sweep.yaml``) and its ``sweep`` block."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sts_repro.config.episode import DisturbanceConfig, EpisodeConfig, EvaluationConfig
from sts_repro.config.outputs import LoggingConfig, PathsConfig
from sts_repro.config.plant import PlantConfig
from sts_repro.config.uncertainty_models import (
    ActuationConfig,
    ControllerModelConfig,
    FrictionConfig,
    HumanConfig,
    SensingConfig,
)


@dataclass
class SweepConfig:
    controller: str | None  # a key of `controllers`; the grid sweeps it
    joints: str  # the grid's disturbed joints, comma-separated (hydra.sweeper.params)
    magnitudes_nm: list[float]  # every job runs each of them (one job per controller x joint)


@dataclass
class SweepStageConfig:
    """``conf/sweep.yaml``."""

    sweep: SweepConfig
    plant: PlantConfig
    paths: PathsConfig
    episode: EpisodeConfig
    evaluation: EvaluationConfig
    disturbance: DisturbanceConfig
    logging: LoggingConfig
    controllers: dict[str, Any]  # each typed by its own controller schema
    # The uncertainty models (docs/uncertainty.md), neutral by default.
    controller_model: ControllerModelConfig
    friction: FrictionConfig
    sensing: SensingConfig
    actuation: ActuationConfig
    human: HumanConfig
