"""The closed loop's uncertainty models, one group each: ``controller_model``
(``conf/controller_model/*.yaml``), ``friction`` (``conf/friction/*.yaml``), ``sensing``
(``conf/sensing/*.yaml``), ``actuation`` (``conf/actuation/*.yaml``) and ``human``
(``conf/human/*.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

from sts_repro.config.plant import PlantConfig
from sts_repro.config.values import JointValues


@dataclass
class ControllerModelConfig:
    """The ``controller_model`` group: what the model-based controllers know of the plant."""

    source: str  # nominal | plant
    plant: PlantConfig | None  # nominal: its subject and segments are the model's person


@dataclass
class FrictionConfig:
    """The ``friction`` group: Coulomb and viscous friction of the six actuated hinges."""

    coulomb_nm: JointValues  # MuJoCo frictionloss
    viscous_nms_per_rad: JointValues  # added to plant.joints.damping_nms_per_rad


@dataclass
class SensingConfig:
    """The ``sensing`` group: what the joint sensors report to every controller."""

    counts_per_rev: int | None  # null: angles exact
    velocity: str  # state | difference
    velocity_cutoff_hz: float | None  # the difference's first-order low-pass; null: none
    angle_noise_deg: float
    velocity_noise_deg_s: float
    seed: int


@dataclass
class ActuationConfig:
    """The ``actuation`` group: how a torque command reaches the joint."""

    delay_ms: float  # whole physics ticks
    bandwidth_hz: float | None  # first-order torque lag; null: none


@dataclass
class HumanConfig:
    """The ``human`` group: the person's share of the reference's joint torque."""

    assist_fraction: float  # 0-1 of the inverse-dynamics torque
    delay_ms: float  # neuromuscular delay, whole physics ticks
