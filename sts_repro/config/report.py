"""The report stage's primary config (``conf/report.yaml``) and its ``report`` block."""

from __future__ import annotations

from dataclasses import dataclass

from sts_repro.config.episode import DisturbanceConfig
from sts_repro.config.outputs import PathsConfig
from sts_repro.config.plant import PlantConfig
from sts_repro.config.reference import OpenSimReferenceConfig


@dataclass
class ClaimsConfig:
    improvement_pp: float
    value_factor: float
    insensitive_fraction: float  # C4: RMSE growth per Nm under this share of Table 10's


@dataclass
class ReportConfig:
    claims: ClaimsConfig
    smoke: bool = False  # `make smoke`: REPORT.md says first that its numbers are a smoke run's


@dataclass
class ReportStageConfig:
    """``conf/report.yaml``."""

    report: ReportConfig
    paths: PathsConfig
    plant: PlantConfig  # the torque floor: inverse dynamics of the reference on the plant
    disturbance: DisturbanceConfig  # the sweep's window, for the implied stiffness
    recording: OpenSimReferenceConfig  # the shared recording: the 10 s normalisation finding
