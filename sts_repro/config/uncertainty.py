"""The ``uncertainty`` group (``conf/uncertainty/default.yaml``): the uncertainty study.

The study's primary config, ``conf/uncertainty.yaml``, has no schema of its own: it is
``conf/evaluate.yaml`` (typed group by group) with this group and a ``reference``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sts_repro.config.population import PopulationConfig


@dataclass
class UncertaintyFailureConfig:
    rmse_bound_deg: float  # a run fails above this RMSE on any joint (or when it diverges)


@dataclass
class UncertaintyVerdictConfig:
    proposed: str
    baselines: list[str]
    level_fraction: float  # of an axis's levels the proposed must win for the thesis to hold
    randomised: str | None = None  # the population-trained scheduler, compared with `proposed`


@dataclass
class UncertaintyConfig:
    """The ``uncertainty`` group: the study's axes, levels, controllers and subjects."""

    axis: str | None  # the job's axis (the multirun sweeps it)
    controller: str | None  # the job's controller (the multirun sweeps it)
    out_dir: str
    series_rate_hz: float
    population: PopulationConfig
    failure: UncertaintyFailureConfig
    verdict: UncertaintyVerdictConfig
    controllers: list[Any]  # {name, overrides}
    axes: dict[str, Any]  # name -> {subjects, levels: [{name, overrides[, segment_perturbation]}]}
