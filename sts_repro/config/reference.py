"""The ``reference`` group (``conf/reference/*.yaml``): the sit-to-stand reference's source.

``common.yaml`` is typed by :class:`ReferenceCommonConfig`, ``synthetic.yaml`` by
:class:`SyntheticReferenceConfig`, ``opensim.yaml`` by :class:`OpenSimReferenceConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

from sts_repro.config.values import JointValues, PostureValues


@dataclass
class PhasesConfig:
    onset_fraction: float
    mid_fraction: float
    final_fraction: float


@dataclass
class ReferenceCommonConfig:
    """What every reference source shares (``conf/reference/common.yaml``)."""

    source: str
    cutoff_hz: float
    filter_order: int
    duration_s: float
    rate_hz: float
    phases: PhasesConfig


@dataclass
class SyntheticTimingConfig:
    trunk_flexion_start: float
    seat_off: float
    rise_end: float


@dataclass
class SyntheticBalanceConfig:
    com_margin_m: float
    hip_max_deg: float
    hip_min_deg: float
    ankle_range_deg: list[float]
    softness_m: float


@dataclass
class ArmAnglesConfig:
    """Both arms' shoulder and elbow flexion, deg."""

    shoulder: float
    elbow: float


@dataclass
class SyntheticConfig:
    raw_rate_hz: float
    raw_duration_s: float
    seated_deg: PostureValues
    final_deg: PostureValues
    lumbar_per_hip: float
    timing: SyntheticTimingConfig
    balance: SyntheticBalanceConfig
    seat_off_arms_deg: ArmAnglesConfig  # the arm swing's peak, at seat-off


@dataclass
class SyntheticReferenceConfig(ReferenceCommonConfig):
    synthetic: SyntheticConfig


@dataclass
class RiseWindowConfig:
    start_s: float | None
    end_s: float | None


@dataclass
class RiseDetectConfig:
    onset_speed_deg_s: float
    upright_knee_deg: float
    upright_hip_deg: float
    seated_hip_min_deg: float
    seated_knee_min_deg: float
    seated_knee_speed_deg_s: float


@dataclass
class OpenSimConfig:
    path: str
    side: str
    in_degrees: bool | None
    signs: JointValues
    rise: str  # auto | all | k (1-based): sts_repro/reference/rises.py
    window: RiseWindowConfig
    detect: RiseDetectConfig
    arms: str  # recorded | along_torso (sts_repro/reference/opensim.py)
    seated: str  # hold | recorded: knee and ankle while seated
    seated_release_fraction: float  # of the cycle, after seat-off
    seat_lag_max_fraction: float  # of the cycle: hips off the plant's seat after seat-off


@dataclass
class OpenSimReferenceConfig(ReferenceCommonConfig):
    opensim: OpenSimConfig
