"""The interface every low-level joint controller implements.

A controller is reset at the start of an episode and then asked, at every 1 kHz physics
tick, for the joint torques. It sees the measured state of all six actuated joints and
the reference of the three joint types; it returns the unsaturated torque command. The
closed loop (:mod:`sts_repro.task`) clips to the actuator limits and applies it.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """Joint-space torque controller, run at the physics rate.

    Shapes: ``q`` and ``qd`` are ``(2, 3)`` (sides right, left x joints hip, knee,
    ankle), radians and rad/s. ``q_ref``, ``qd_ref``, ``qdd_ref`` are ``(3,)`` and apply
    to both sides. The return value is a ``(2, 3)`` torque in Nm.
    """

    name: str

    def reset(self) -> None:
        """Clear integrators, adaptive weights and filters for a new episode."""

    def torque(
        self,
        time_s: float,
        q: np.ndarray,
        qd: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray,
        qdd_ref: np.ndarray,
    ) -> np.ndarray:
        """Return the ``(2, 3)`` torque command in Nm."""
