"""The tune stage's primary config (``conf/tune.yaml``): the train stage's with ``tune``."""

from __future__ import annotations

from dataclasses import dataclass

from sts_repro.config.train import TrainStageConfig


@dataclass
class TuneConfig:
    """The search for the best constant gain scales (``tune`` in ``conf/tune.yaml``)."""

    trials: int  # episodes of the training environment, one per trial
    seed: int  # of Optuna's TPE sampler
    start_scales: list[float]  # uniform scales tried first, within the budget
    out_dir: str  # best_scales.json and trials.csv here


@dataclass
class TuneStageConfig(TrainStageConfig):
    """``conf/tune.yaml``: the train stage's config (its environment, reward and
    controller) with the ``tune`` block."""

    tune: TuneConfig
