"""The train stage's primary config (``conf/train.yaml``) and its blocks: ``train`` and
the training environment's ``env``.

``conf/train_population.yaml`` is ``conf/train.yaml`` with ``train.population`` and a
``reference`` set, typed by the same schema.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sts_repro.config.controller import RBFMFACConfig
from sts_repro.config.episode import EpisodeConfig
from sts_repro.config.outputs import LoggingConfig, PathsConfig
from sts_repro.config.plant import PlantConfig
from sts_repro.config.population import PopulationConfig
from sts_repro.config.td3 import TD3Config
from sts_repro.config.uncertainty_models import (
    ActuationConfig,
    ControllerModelConfig,
    FrictionConfig,
    HumanConfig,
    SensingConfig,
)


@dataclass
class TrainConfig:
    seeds: list[int]  # trained together in one process; the proposed controller's by default
    reference_path: str
    out_dir: str
    episodes: int
    max_episode_steps: int | None  # null: the whole reference
    checkpoint_every: int
    resume: bool
    average_window: int
    torch_threads: list[int]  # the counts the run chooses among (rl/thread_governor.py)
    log_every_episodes: int  # one log line per this many episodes of all seeds
    # each seed's recording: <paths.rerun_dir>/<recording_name>_seed_<k>.rrd, one name per
    # stage so that train_population does not overwrite the paper's training's
    recording_name: str = "train"
    # none | population: each episode on a subject drawn from `population` (domain
    # randomisation; sts_repro/rl/randomize.py)
    randomize: str = "none"
    population: PopulationConfig | None = None


@dataclass
class RewardConfig:
    w_p: float
    w_v: float
    w_tau: float
    e2_k1: str = "in_force"  # in_force | nominal: the k1 of the reward's e2
    weights: str = "fixed"  # fixed | normalised (by one episode at the nominal gains)
    tracking_share: float = 1.0 / 3.0  # normalised: the e1 term's share at the nominal gains


@dataclass
class ObsScaleConfig:
    e1_deg: float
    e2_deg_s: float
    q_deg: float
    q_d_deg: float
    tau_prev_nm: float
    rho: float


@dataclass
class EnvConfig:
    """The training environment around the task (``env`` in ``conf/train.yaml``)."""

    control_timestep_s: float
    duration_s: float | None  # null: the whole reference
    unsafe_error_deg: float
    reward: RewardConfig
    obs_scale: ObsScaleConfig


@dataclass
class TrainStageConfig:
    """``conf/train.yaml``."""

    train: TrainConfig
    env: EnvConfig
    plant: PlantConfig
    paths: PathsConfig
    episode: EpisodeConfig
    td3: TD3Config
    controller: RBFMFACConfig  # the low-level controller inside the environment
    controllers: dict[str, Any]  # `proposed`, for its scheduler.seeds (train.seeds)
    logging: LoggingConfig
    # The uncertainty models (docs/uncertainty.md), neutral by default.
    controller_model: ControllerModelConfig
    friction: FrictionConfig
    sensing: SensingConfig
    actuation: ActuationConfig
    human: HumanConfig
    reference: Any  # train.randomize=population: the subjects' references' source (else null)
