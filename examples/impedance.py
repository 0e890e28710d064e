r"""Impedance control with a feedforward from the reference, as a user's controller.

The joint behaves as a spring-damper about the reference, on top of the torque the
nominal model needs to follow the reference exactly (its inverse dynamics, ``mj_rne``):

.. math::

    \tau = K (q_{ref} - q) + D (\dot q_{ref} - \dot q)
         + M(q_{ref})\,\ddot q_{ref} + c(q_{ref}, \dot q_{ref}) + g(q_{ref})

``K`` (Nm/rad) and ``D`` (Nm s/rad) are physical impedances, lower than a tracking
controller's gains: the feedforward does the bulk of the work and the user feels a
compliant joint. The model is the nominal subject's (``controller_model``), never the
plant; it carries no seat, so before seat-off it over-estimates the load, as SMC's
equivalent control does.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from pd_gravity import NominalDynamics

from sts_repro.controllers import per_joint


class ImpedanceFeedforward:
    """``tau = K e + D de + ID(q_ref, qd_ref, qdd_ref)`` on the nominal model.

    Parameters
    ----------
    name : the controller's name in every artifact.
    stiffness_nm_per_rad, damping_nms_per_rad : ``{hip, knee, ankle}`` impedances.
    model : the nominal model (``build_controller`` passes it).
    """

    def __init__(
        self,
        name: str,
        stiffness_nm_per_rad: Mapping[str, float],
        damping_nms_per_rad: Mapping[str, float],
        model,
    ) -> None:
        self.name = name
        self.stiffness = per_joint(stiffness_nm_per_rad, "stiffness_nm_per_rad", "nonnegative")
        self.damping = per_joint(damping_nms_per_rad, "damping_nms_per_rad", "nonnegative")
        self.dynamics = NominalDynamics(model)

    def reset(self) -> None:
        """Nothing to clear: the law has no state."""

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """The ``(2, 3)`` torque command, Nm."""
        feedforward = self.dynamics.torque_nm(q_ref, qd_ref, qdd_ref)
        return self.stiffness * (q_ref - q) + self.damping * (qd_ref - qd) + feedforward
