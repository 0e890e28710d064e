"""The ``plant`` group (``conf/plant/default.yaml``): the human + exoskeleton model
(``sts_repro.model``)."""

from __future__ import annotations

from dataclasses import dataclass

from sts_repro.config.values import JointValues, PostureValues


@dataclass
class SubjectConfig:
    mass_kg: float
    height_m: float


@dataclass
class SegmentFractionsConfig:
    """Winter's fractions of one segment (of body mass, of height, of the segment length)."""

    mass_fraction: float
    length_fraction: float
    com_fraction: float
    gyration_fraction: float


@dataclass
class SegmentsConfig:
    hat: SegmentFractionsConfig
    pelvis: SegmentFractionsConfig  # the HAT below the lumbar joint
    thigh: SegmentFractionsConfig
    shank: SegmentFractionsConfig
    foot: SegmentFractionsConfig
    # The arm's rows, parts of the HAT (sts_repro.model.anthropometry.hat_parts).
    upper_arm: SegmentFractionsConfig
    forearm: SegmentFractionsConfig
    hand: SegmentFractionsConfig


@dataclass
class GeometryConfig:
    hip_separation_fraction: float
    ankle_height_fraction: float
    heel_fraction: float
    thigh_radius_m: float
    shank_radius_m: float
    trunk_radius_m: float
    shoulder_separation_fraction: float  # between the glenohumeral joints / height
    arm_radius_m: float
    seat_contact_radius_m: float
    seat_contact_offset_m: float
    exo_lateral_offset_m: float


@dataclass
class ExoLinkConfig:
    """One exoskeleton link of the paper's Table 1."""

    link: str
    segment: str
    origin: str
    bilateral: bool
    mass_kg: float
    com_m: list[float]
    inertia_gm2: list[float]


@dataclass
class JointRangesConfig:
    """``[low, high]`` of each hinge, deg."""

    hip: list[float]
    knee: list[float]
    ankle: list[float]
    hip_rotation: list[float]
    trunk: list[float]
    shoulder: list[float]
    elbow: list[float]


@dataclass
class JointsConfig:
    damping_nms_per_rad: float
    armature_kgm2: float
    actuator_armature_kgm2: float
    hip_rotation_stiffness_nm_per_rad: float
    hip_rotation_damping_nms_per_rad: float
    range_deg: JointRangesConfig


@dataclass
class PosturesConfig:
    seated: PostureValues
    standing: PostureValues


@dataclass
class TrunkServoConfig:
    """The human's servo on the lumbar joint (PD plus the trunk's bias torque)."""

    stiffness_nm_per_rad: float
    damping_nms_per_rad: float


@dataclass
class ArmServoConfig:
    """The human's servos on the shoulder and elbow hinges (each a PD plus the bias torque
    at its joint, as the trunk's), the same gains on both sides."""

    shoulder: TrunkServoConfig
    elbow: TrunkServoConfig


@dataclass
class PhysicsConfig:
    timestep_s: float
    weld_solref: list[float]


@dataclass
class PlantConfig:
    """The ``plant`` group: the human + exoskeleton model (``sts_repro.model``)."""

    subject: SubjectConfig
    segments: SegmentsConfig
    geometry: GeometryConfig
    exoskeleton: dict[str, ExoLinkConfig]
    joints: JointsConfig
    torque_limit_nm: JointValues
    trunk_servo: TrunkServoConfig
    arm_servo: ArmServoConfig
    postures_deg: PosturesConfig
    physics: PhysicsConfig
