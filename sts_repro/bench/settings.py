"""The ``bench`` config node and the clocks a benchmark can time with."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

CLOCKS: dict[str, Callable[[], float]] = {
    "process": time.process_time,
    "wall": time.perf_counter,
}
"""The timers a benchmark can use (``bench.clock``)."""


class BenchError(ValueError):
    """A benchmark setting or input is invalid (one line)."""


@dataclass(frozen=True)
class BenchSettings:
    """The ``bench`` config node (its values live in ``conf/bench.yaml``).

    Attributes
    ----------
    repeats : interleaved repetitions of every throughput measurement (median reported).
    raw_steps : physics steps per raw measurement, in chunks of ``chunk_steps`` that each
        restart from the held posture.
    settle_s : how long the PD settles a posture before its torques are frozen, s.
    tick_calls : controller calls per per-tick cost measurement.
    scheduler_calls : gain-scheduler (actor) calls per measurement.
    policy_seed : the trained seed whose ``policy.pt`` the proposed controller uses when it
        exists; otherwise a freshly initialised actor of the same shape.
    td3 : run the TD3 training benchmarks.
    td3_updates : gradient updates per variant and thread count in the update benchmark.
    td3_threads : torch thread counts of the update benchmark.
    td3_seeds : numbers of seeds in one agent group of the update benchmark.
    env_episodes : episodes of the TD3 environment benchmark.
    co_load_updates : updates of each training probe beside a busy core and idle
        (:mod:`sts_repro.bench.co_load`; 0: not run).
    clock : ``process`` (CPU time of this process: what the code costs, whatever else
        the shared machine runs) or ``wall`` (elapsed time).
    """

    repeats: int
    raw_steps: int
    chunk_steps: int
    settle_s: float
    tick_calls: int
    scheduler_calls: int
    policy_seed: int
    td3: bool
    td3_updates: int
    td3_threads: tuple[int, ...]
    td3_seeds: tuple[int, ...]
    env_episodes: int
    co_load_updates: int
    clock: str

    @classmethod
    def from_config(cls, node: Mapping[str, Any]) -> BenchSettings:
        """From the ``bench`` node (:class:`sts_repro.config.BenchConfig`; its ``only`` is
        read where the controllers are chosen)."""
        values = {k: node[k] for k in cls.__dataclass_fields__}
        values["td3_threads"] = tuple(values["td3_threads"])
        values["td3_seeds"] = tuple(values["td3_seeds"])
        settings = cls(**values)
        for key in ("repeats", "raw_steps", "chunk_steps", "tick_calls", "scheduler_calls"):
            if not int(getattr(settings, key)) >= 1:
                raise BenchError(f"bench.{key}={getattr(settings, key)} must be >= 1")
        if settings.clock not in CLOCKS:
            raise BenchError(f"bench.clock={settings.clock!r}: expected one of {', '.join(CLOCKS)}")
        if settings.raw_steps % settings.chunk_steps:
            raise BenchError(
                f"bench.raw_steps={settings.raw_steps} must be a multiple of "
                f"bench.chunk_steps={settings.chunk_steps}"
            )
        return settings
