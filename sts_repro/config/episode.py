"""The closed-loop run: the ``episode`` group (``conf/episode/default.yaml``), the
``evaluation`` group (``conf/evaluation/default.yaml``) and the ``disturbance`` group
(``conf/disturbance/default.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EpisodeConfig:
    """The ``episode`` group: the agent step and the error bound that ends a run, the one
    place of both (the evaluation and the training environment interpolate them)."""

    control_timestep_s: float
    error_bound_deg: float


@dataclass
class EvaluationConfig:
    """The ``evaluation`` group: closed-loop runs of evaluate, the sweep and the bench."""

    reference_path: str
    duration_s: float | None  # null: the whole reference
    error_bound_deg: float
    control_timestep_s: float
    only: list[str] | None  # evaluate: a subset of `controllers`


@dataclass
class DisturbanceConfig:
    joint: str | None  # null: no disturbance
    magnitude_nm: float
    start_s: float
    duration_s: float
    sides: list[str]
