"""The actuation model (the ``actuation`` group): how a torque command reaches the
joint, a delay of whole ticks and a first-order torque bandwidth.

The loop applies it every tick in :func:`~sts_repro.task.tick._command`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sts_repro.task.levels import _set_levels

_ACTUATION_RULES = {"delay_ms": ">= 0", "bandwidth_hz": "> 0"}
"""The numeric keys of an actuation level and the rule each must meet."""


@dataclass(frozen=True)
class Actuation:
    r"""How a torque command reaches the joint (the ``actuation`` group; default ideal).

    The command, clipped to the actuator limits, is applied ``delay_ms`` later (a ring
    buffer of whole physics ticks, zero before the first command arrives), through a
    first-order lag of bandwidth ``f_b`` (null: none), exact for a command held over
    each tick:

    .. math:: \tau_k = \tau_{k-1} + \alpha (u_{k-d} - \tau_{k-1}), \qquad
              \alpha = 1 - \exp(-2 \pi f_b dt)
    """

    delay_ms: float = 0.0
    bandwidth_hz: float | None = None

    def __post_init__(self) -> None:
        _set_levels(self, "actuation", _ACTUATION_RULES)

    @classmethod
    def from_config(cls, node: Mapping | None) -> Actuation:
        """From an ``actuation`` node (:class:`sts_repro.config.ActuationConfig`)."""
        if node is None:
            return cls()
        return cls(**{key: node[key] for key in _ACTUATION_RULES})

    @property
    def ideal(self) -> bool:
        return self.delay_ms == 0.0 and self.bandwidth_hz is None

    def kernel_params(self, timestep_s: float) -> np.ndarray:
        """``params`` of :func:`~sts_repro.task.tick._command`: (the lag's ``alpha``, 1 when
        it acts), at a physics step of ``timestep_s``."""
        bandwidth = self.bandwidth_hz
        return np.array(
            [
                1.0 if bandwidth is None else -math.expm1(-2 * np.pi * bandwidth * timestep_s),
                0.0 if bandwidth is None else 1.0,
            ]
        )
