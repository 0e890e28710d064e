"""The human in the plant: the servos of the person's own joints, and the person's help
at the exoskeleton's joints (the ``human`` group).

The loop runs the human's servos on the human's joints (the lumbar hinge, and the
shoulder and elbow hinges of both arms, :data:`~sts_repro.model.builder.HUMAN_HINGES`)
every tick (:func:`~sts_repro.task.tick._gather_state_and_hold_human`), each a PD
towards the reference's angle of its joint plus the bias torque at the joint,

.. math:: \\tau_j = K_j (\\theta_{ref,j} - \\theta_j) + B_j (\\dot\\theta_{ref,j} - \\dot\\theta_j)
          + b_j(q, \\dot q)

where ``b_j`` is MuJoCo's bias force at the joint's dof: the gravity torque about the
joint of what it carries (the gravity support) and its velocity-product terms. Their
torques go to the plant's ``<joint>_servo`` actuators; no controller sees or commands
them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.model.builder import HUMAN_HINGES
from sts_repro.task.levels import _set_levels

_HUMAN_RULES = {"assist_fraction": "in [0, 1]", "delay_ms": ">= 0"}
"""The numeric keys of a human level and the rule each must meet."""


@dataclass(frozen=True)
class HumanAssist:
    r"""The person's own joint torque (the ``human`` group; default passive).

    The person supplies ``assist_fraction`` of the torque the reference needs, ``delay_ms``
    late (the neuromuscular delay), on every actuated joint of both legs:

    .. math:: \tau_{h,k} = f\, \tau_{ID}(\max(k - d, 0))

    with ``tau_ID`` the per-side inverse dynamics of the reference on the plant
    (:meth:`~sts_repro.task.closed_loop.ClosedLoop.required_torque`). It acts through
    ``qfrc_applied``: it is not an exoskeleton torque, and no controller models it.
    """

    assist_fraction: float = 0.0
    delay_ms: float = 0.0

    def __post_init__(self) -> None:
        _set_levels(self, "human", _HUMAN_RULES)

    @classmethod
    def from_config(cls, node: Mapping | None) -> HumanAssist:
        """From a ``human`` node (:class:`sts_repro.config.HumanConfig`)."""
        if node is None:
            return cls()
        return cls(**{key: node[key] for key in _HUMAN_RULES})

    @property
    def passive(self) -> bool:
        return self.assist_fraction == 0.0


def _human_servo_gains(plant_cfg: Mapping) -> np.ndarray:
    """``(k, 2)`` ``[K, B]`` of the human's servos (N m/rad, N m s/rad) in
    :data:`~sts_repro.model.builder.HUMAN_HINGES` order, from ``plant.trunk_servo`` and
    ``plant.arm_servo.{shoulder, elbow}``."""
    keys = {"trunk": "trunk_servo", "shoulder": "arm_servo.shoulder", "elbow": "arm_servo.elbow"}
    gains = {}
    for kind, key in keys.items():
        node = plant_cfg
        for part in key.split("."):
            if part not in node:
                raise PlantConfigError(f"plant.{key} is missing")
            node = node[part]
        values = []
        for name in ("stiffness_nm_per_rad", "damping_nms_per_rad"):
            value = float(node[name])
            if not (np.isfinite(value) and value >= 0):
                raise PlantConfigError(f"plant.{key}.{name} must be >= 0, got {value}")
            values.append(value)
        gains[kind] = values
    return np.array([gains[kind] for _, kind in HUMAN_HINGES])
