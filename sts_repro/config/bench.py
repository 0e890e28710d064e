"""The bench stage's primary config (``conf/bench.yaml``) and its ``bench`` block."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sts_repro.config.episode import EpisodeConfig, EvaluationConfig
from sts_repro.config.outputs import PathsConfig
from sts_repro.config.plant import PlantConfig


@dataclass
class BenchConfig:
    only: list[str] | None  # a subset of `controllers`
    repeats: int
    raw_steps: int
    chunk_steps: int
    settle_s: float
    tick_calls: int
    scheduler_calls: int
    policy_seed: int
    td3: bool
    td3_updates: int
    td3_threads: list[int]
    td3_seeds: list[int]  # seeds in one agent group of the update benchmark
    env_episodes: int
    co_load_updates: int  # of each training probe idle and beside a busy core; 0: none
    clock: str


@dataclass
class BenchStageConfig:
    """``conf/bench.yaml``."""

    bench: BenchConfig
    plant: PlantConfig
    paths: PathsConfig
    episode: EpisodeConfig
    evaluation: EvaluationConfig
    controllers: dict[str, Any]  # each typed by its own controller schema
