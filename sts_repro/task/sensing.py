"""The sensing model (the ``sensing`` group): what the joint sensors report to the
controllers, the encoder's quantisation, the velocity estimate and the noise.

The loop applies it every tick in
:func:`~sts_repro.task.tick._gather_sensed_state_and_hold_human`, with the episode's
noise drawn in :meth:`~sts_repro.task.closed_loop.ClosedLoop.reset`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.task.levels import _set_levels

VELOCITY_SOURCES: tuple[str, ...] = ("state", "difference")
"""``sensing.velocity``: the true joint velocity, or a filtered difference of the angle."""

_SENSING_RULES = {
    "velocity_cutoff_hz": "> 0",
    "angle_noise_deg": ">= 0",
    "velocity_noise_deg_s": ">= 0",
}
"""The numeric keys of a sensing level and the rule each must meet."""


@dataclass(frozen=True)
class Sensing:
    r"""What the joint sensors report (the ``sensing`` group; every default is ideal).

    Per actuated joint and tick, with ``q`` the true angle:

    .. math:: \hat q = \Delta\,\mathrm{round}(q / \Delta) + n_q, \qquad
              \Delta = 2\pi / \text{counts\_per\_rev}

    and the velocity either the true ``qd`` (``velocity="state"``) or the backward
    difference ``(\hat q_k - \hat q_{k-1}) / dt`` through a first-order low-pass of
    cutoff ``f_c``, ``v_k = v_{k-1} + \alpha (r_k - v_{k-1})``,
    ``\alpha = 1 - \exp(-2 \pi f_c dt)`` (no filter when ``f_c`` is null); plus
    ``n_v``. The noises are Gaussian, standard deviations ``angle_noise_deg`` and
    ``velocity_noise_deg_s``, drawn for each episode from a generator seeded by ``seed``.
    """

    counts_per_rev: int | None = None
    velocity: str = "state"
    velocity_cutoff_hz: float | None = None
    angle_noise_deg: float = 0.0
    velocity_noise_deg_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        counts = self.counts_per_rev
        if counts is not None and not (float(counts) == int(counts) and int(counts) > 0):
            raise PlantConfigError(f"sensing.counts_per_rev={counts!r} must be an integer > 0")
        if self.velocity not in VELOCITY_SOURCES:
            raise PlantConfigError(
                f"sensing.velocity={self.velocity!r}: expected one of {', '.join(VELOCITY_SOURCES)}"
            )
        _set_levels(self, "sensing", _SENSING_RULES)

    @classmethod
    def from_config(cls, node: Mapping | None) -> Sensing:
        """From a ``sensing`` node (:class:`sts_repro.config.SensingConfig`); ``None``: ideal."""
        if node is None:
            return cls()
        return cls(
            counts_per_rev=node["counts_per_rev"],
            velocity=str(node["velocity"]),
            **{key: node[key] for key in _SENSING_RULES},
            seed=int(node["seed"]),
        )

    @property
    def ideal(self) -> bool:
        """The controllers see the true state."""
        return (
            self.counts_per_rev is None
            and self.velocity == "state"
            and self.angle_noise_deg == 0.0
            and self.velocity_noise_deg_s == 0.0
        )

    def kernel_params(self, timestep_s: float) -> np.ndarray:
        """``params`` of :func:`~sts_repro.task.tick._gather_sensed_state_and_hold_human`:
        (quantum ``2 pi / counts`` rad or 0 for none, 1 for the difference velocity, the
        low-pass ``alpha``, dt s), at a physics step of ``timestep_s``."""
        dt = timestep_s
        cutoff = self.velocity_cutoff_hz
        return np.array(
            [
                0.0 if self.counts_per_rev is None else 2 * np.pi / int(self.counts_per_rev),
                1.0 if self.velocity == "difference" else 0.0,
                1.0 if cutoff is None else -math.expm1(-2 * np.pi * cutoff * dt),
                dt,
            ]
        )
