"""The ``controller`` group (``conf/controller/*.yaml``): one schema per controller class.

``pid.yaml`` is typed by :class:`PIDConfig`, ``lqr.yaml`` by :class:`LQRConfig`,
``smc.yaml`` by :class:`SMCConfig`, ``smc_oracle.yaml`` by :class:`SMCOracleConfig`, and
``mfac.yaml``, ``rbf_mfac*.yaml``, ``proposed*.yaml`` by :class:`RBFMFACConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sts_repro.config.values import JointValues


@dataclass
class PIDConfig:
    _target_: str
    name: str
    error_unit: str
    dt_s: float
    anti_windup: str
    kp: JointValues
    ki: JointValues
    kd: JointValues


@dataclass
class LQRConfig:
    _target_: str
    name: str
    error_unit: str
    design: str
    dt_s: float
    # A keyframe name or {hip, knee, ankle[, trunk]} in deg: two types, which a schema
    # cannot union.
    design_posture: Any
    q_pos: JointValues
    q_vel: JointValues
    r: JointValues


@dataclass
class SMCConfig:
    _target_: str
    name: str
    error_unit: str
    lam: JointValues
    k: JointValues
    phi: JointValues


@dataclass
class SMCOracleConfig(SMCConfig):
    """``smc_oracle``: SMC whose model is the plant itself (an upper bound)."""

    model_source: str  # plant


@dataclass
class RBFConfig:
    width: float
    input_unit: str | None
    # null, or per joint type five centres, each an angle (deg) or [q, qd, q_d, qd_d].
    # Untyped: OmegaConf cannot override a typed node (Optional[...]) that is null.
    centres_deg: Any
    init_weight_std: float
    seed: int
    # true: centres, input scales and width from the reference (rbf_mfac.py), width then
    # a multiple of the mean neighbour spacing; centres_deg must be null.
    along_reference: bool = False


@dataclass
class SchedulerConfig:
    """The TD3 gain scheduler above the RBF-MFAC (the proposed controller)."""

    policy_path: str  # holds "{seed}", filled per run
    seeds: list[int]


@dataclass
class RBFMFACConfig:
    """RBF-MFAC: ``mfac`` and ``rbf_mfac`` without a scheduler, ``proposed`` with one."""

    _target_: str
    name: str
    error_unit: str
    printed_sign: bool
    dt_s: float
    a: JointValues
    k1: JointValues
    k2: JointValues
    k_r: JointValues
    lambda_a: JointValues
    eta: JointValues
    rbf: RBFConfig
    scheduler: SchedulerConfig | None = None
    # The constant gain scale reset() restores: null (1), {k1, k2, k_r} x {hip, knee,
    # ankle} in [0.5, 1.5], or the path of a JSON file of them (the tune stage's).
    gain_scale: Any = None
