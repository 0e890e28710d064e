"""The schema of every config group and stage block: which keys a config holds, and their types.

Each dataclass types one node of the composed config; its fields are the node's keys,
with no defaults: the values live in the ``conf/`` files only. A config file extends
its schema through its defaults list (``- /schema/plant@_here_``), so that Hydra merges
the file onto the typed node: an unknown key or a value of the wrong type, in a file or
an override, stops the composition with the key's full name (``plant.subject.mass_kg``).
:data:`SCHEMAS` lists them under those names; the pipelines register them in Hydra's
``ConfigStore`` (``pipelines/_stage.py``), the library itself never imports Hydra.

What a type cannot say stays with the code that reads the value: a sign or range
(``controller.kp.hip=-1 must be > 0``), a choice among names (``error_unit``,
``disturbance.joint``), a rule across fields (a disturbance window inside the episode).
A key appended with Hydra's ``+`` bypasses a schema by design; :func:`check_no_unknown_keys`
refuses one at the stage entry.

One module per ``conf/`` group, the small related ones together:

- :mod:`~sts_repro.config.plant`: ``conf/plant/``;
- :mod:`~sts_repro.config.controller`: ``conf/controller/``;
- :mod:`~sts_repro.config.reference`: ``conf/reference/``;
- :mod:`~sts_repro.config.td3`: ``conf/td3/``;
- :mod:`~sts_repro.config.episode`: ``conf/episode/``, ``conf/evaluation/``,
  ``conf/disturbance/``;
- :mod:`~sts_repro.config.outputs`: ``conf/logging/``, ``conf/paths/``;
- :mod:`~sts_repro.config.uncertainty_models`: ``conf/controller_model/``,
  ``conf/friction/``, ``conf/sensing/``, ``conf/actuation/``, ``conf/human/``;
- :mod:`~sts_repro.config.population`: ``conf/population/``;
- :mod:`~sts_repro.config.uncertainty`: ``conf/uncertainty/``;
- one per stage with a schema of its own: :mod:`~sts_repro.config.train`
  (``conf/train.yaml``, ``conf/train_population.yaml``), :mod:`~sts_repro.config.tune`,
  :mod:`~sts_repro.config.sweep`, :mod:`~sts_repro.config.bench`,
  :mod:`~sts_repro.config.report`; ``conf/evaluate.yaml``, ``conf/reference.yaml`` and
  ``conf/uncertainty.yaml`` are typed group by group;
- :mod:`~sts_repro.config.values`: the per-joint and posture values several groups hold;
- :mod:`~sts_repro.config.check`: :func:`check_no_unknown_keys`.
"""

from sts_repro.config.bench import BenchConfig, BenchStageConfig
from sts_repro.config.check import ConfigSchemaError, check_no_unknown_keys
from sts_repro.config.controller import (
    LQRConfig,
    PIDConfig,
    RBFConfig,
    RBFMFACConfig,
    SchedulerConfig,
    SMCConfig,
    SMCOracleConfig,
)
from sts_repro.config.episode import DisturbanceConfig, EpisodeConfig, EvaluationConfig
from sts_repro.config.outputs import LoggingConfig, PathsConfig, VideoConfig
from sts_repro.config.plant import (
    ArmServoConfig,
    ExoLinkConfig,
    GeometryConfig,
    JointRangesConfig,
    JointsConfig,
    PhysicsConfig,
    PlantConfig,
    PosturesConfig,
    SegmentFractionsConfig,
    SegmentsConfig,
    SubjectConfig,
    TrunkServoConfig,
)
from sts_repro.config.population import PopulationConfig
from sts_repro.config.reference import (
    ArmAnglesConfig,
    OpenSimConfig,
    OpenSimReferenceConfig,
    PhasesConfig,
    ReferenceCommonConfig,
    RiseDetectConfig,
    RiseWindowConfig,
    SyntheticBalanceConfig,
    SyntheticConfig,
    SyntheticReferenceConfig,
    SyntheticTimingConfig,
)
from sts_repro.config.report import ClaimsConfig, ReportConfig, ReportStageConfig
from sts_repro.config.sweep import SweepConfig, SweepStageConfig
from sts_repro.config.td3 import TD3Config, TD3ExplorationConfig
from sts_repro.config.train import (
    EnvConfig,
    ObsScaleConfig,
    RewardConfig,
    TrainConfig,
    TrainStageConfig,
)
from sts_repro.config.tune import TuneConfig, TuneStageConfig
from sts_repro.config.uncertainty import (
    UncertaintyConfig,
    UncertaintyFailureConfig,
    UncertaintyVerdictConfig,
)
from sts_repro.config.uncertainty_models import (
    ActuationConfig,
    ControllerModelConfig,
    FrictionConfig,
    HumanConfig,
    SensingConfig,
)
from sts_repro.config.values import JointValues, PostureValues

SCHEMAS: dict[str, type] = {
    "plant": PlantConfig,
    "controller/pid": PIDConfig,
    "controller/lqr": LQRConfig,
    "controller/smc": SMCConfig,
    "controller/rbf_mfac": RBFMFACConfig,
    "reference/synthetic": SyntheticReferenceConfig,
    "reference/opensim": OpenSimReferenceConfig,
    "td3": TD3Config,
    "disturbance": DisturbanceConfig,
    "logging": LoggingConfig,
    "paths": PathsConfig,
    "episode": EpisodeConfig,
    "evaluation": EvaluationConfig,
    "train": TrainStageConfig,
    "sweep": SweepStageConfig,
    "bench": BenchStageConfig,
    "report": ReportStageConfig,
    "tune": TuneStageConfig,
    "controller_model": ControllerModelConfig,
    "friction": FrictionConfig,
    "sensing": SensingConfig,
    "actuation": ActuationConfig,
    "human": HumanConfig,
    "controller/smc_oracle": SMCOracleConfig,
    "uncertainty": UncertaintyConfig,
}
"""Every schema under the name a config file extends: ``/schema/<name>@_here_``."""

__all__ = [
    "SCHEMAS",
    "ActuationConfig",
    "ArmAnglesConfig",
    "ArmServoConfig",
    "BenchConfig",
    "BenchStageConfig",
    "ClaimsConfig",
    "ConfigSchemaError",
    "ControllerModelConfig",
    "DisturbanceConfig",
    "EnvConfig",
    "EpisodeConfig",
    "EvaluationConfig",
    "ExoLinkConfig",
    "FrictionConfig",
    "GeometryConfig",
    "HumanConfig",
    "JointRangesConfig",
    "JointValues",
    "JointsConfig",
    "LQRConfig",
    "LoggingConfig",
    "ObsScaleConfig",
    "OpenSimConfig",
    "OpenSimReferenceConfig",
    "PIDConfig",
    "PathsConfig",
    "PhasesConfig",
    "PhysicsConfig",
    "PlantConfig",
    "PopulationConfig",
    "PostureValues",
    "PosturesConfig",
    "RBFConfig",
    "RBFMFACConfig",
    "ReferenceCommonConfig",
    "ReportConfig",
    "ReportStageConfig",
    "RewardConfig",
    "RiseDetectConfig",
    "RiseWindowConfig",
    "SMCConfig",
    "SMCOracleConfig",
    "SchedulerConfig",
    "SegmentFractionsConfig",
    "SegmentsConfig",
    "SensingConfig",
    "SubjectConfig",
    "SweepConfig",
    "SweepStageConfig",
    "SyntheticBalanceConfig",
    "SyntheticConfig",
    "SyntheticReferenceConfig",
    "SyntheticTimingConfig",
    "TD3Config",
    "TD3ExplorationConfig",
    "TrainConfig",
    "TrainStageConfig",
    "TrunkServoConfig",
    "TuneConfig",
    "TuneStageConfig",
    "UncertaintyConfig",
    "UncertaintyFailureConfig",
    "UncertaintyVerdictConfig",
    "VideoConfig",
    "check_no_unknown_keys",
]
