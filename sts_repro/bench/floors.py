"""Every stage of the last ``make reproduce`` against its floor: the time its work would
take with no framework around it.

- ``train``, ``train_population``: the plain-PyTorch update plus the run's env stepping
  (``floor_minutes`` of :func:`sts_repro.bench.td3.training_targets`, summed over the
  stage's seed groups).
- ``evaluate``, ``sweep``, ``uncertainty``: their rollouts at this benchmark's closed-loop
  speed, divided by the cores the stage runs on. The rollouts are counted from the
  stage's outputs: every rollout ``.npz`` it wrote (full rate or thinned, its time axis
  ``t`` spans the physics steps it ran), each at the speed of its controller's row in
  the closed-loop benchmark (or of the row whose name its name contains, e.g. ``smc``
  for ``smc_oracle``; else the median row). A multirun stage runs on its launcher's
  workers (``jobs/multirun.yaml``'s ``hydra.launcher.n_jobs``), at most the machine's
  cores.
- ``reference``, ``tune``, ``report``: no floor (listed without a verdict).

A stage's time is its whole process in the last ``make reproduce``
(``reproduce_timing.json``), or, for a stage that run skipped, the run that made its
outputs (``.stamps/<stage>.json``).
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

STAGE_FLOOR_TARGET = 1.25
"""A stage's time / its floor every stage should reach."""

STUDY_FLOOR_TARGET = 1.5
"""The uncertainty study's (its cells compose configs, compile plants, build references)."""

STAGES = (
    "reference",
    "train",
    "train_population",
    "tune",
    "evaluate",
    "sweep",
    "uncertainty",
    "report",
)
"""The stages of ``make reproduce``, in its order."""

ROLLOUT_FILES: dict[str, tuple[str, str]] = {
    "evaluate": ("evaluation", "*.npz"),
    "sweep": ("sweep", "cells/**/*.npz"),
    "uncertainty": ("uncertainty", "cells/**/*.npz"),
}
"""The rollout stages' output directory below ``paths.artifacts_dir`` and their rollouts."""

TRAINING_DIRS = {"train": "training", "train_population": "training_population"}


def stage_times(artifacts_dir: Path) -> dict[str, dict[str, Any]]:
    """``{stage: {"wall_time_s", "source"}}`` of the last ``make reproduce``: the stage's
    process in ``reproduce_timing.json``, or the stamp of its last run when it skipped."""
    path = artifacts_dir / "reproduce_timing.json"
    record = json.loads(path.read_text()) if path.exists() else {}
    times = {}
    for stage in STAGES:
        entry = record.get(stage) or {}
        if isinstance(entry.get("wall_time_s"), int | float):
            times[stage] = {"wall_time_s": float(entry["wall_time_s"]), "source": "last run"}
            continue
        stamp = artifacts_dir / ".stamps" / f"{stage}.json"
        if stamp.exists():
            wall = json.loads(stamp.read_text()).get("wall_time_s")
            if isinstance(wall, int | float):
                times[stage] = {"wall_time_s": float(wall), "source": "skipped; earlier run"}
    return times


def rollout_steps(paths: Sequence[Path], tick_s: float) -> dict[str, int]:
    """``{controller: physics steps}`` of the rollout ``.npz`` files ``paths``: each
    spans ``(t[-1] - t[0]) / tick_s`` steps."""
    steps: dict[str, int] = {}
    for path in paths:
        with np.load(path, allow_pickle=False) as arrays:
            t, name = arrays["t"], str(arrays["controller"])
        steps[name] = steps.get(name, 0) + int(round((float(t[-1]) - float(t[0])) / tick_s))
    return steps


def controller_rate(name: str, rates: Mapping[str, float]) -> tuple[float, str]:
    """The closed-loop steps/s of controller ``name`` and the benchmark row it is from:
    its own, else the longest row name it contains, else the median of the rows."""
    if name in rates:
        return rates[name], name
    within = sorted((r for r in rates if r in name), key=len, reverse=True)
    if within:
        return rates[within[0]], within[0]
    return statistics.median(rates.values()), "median"


def launcher_cores(stage_dir: Path, cpus: int) -> int:
    """The workers a multirun stage ran on: its ``hydra.launcher.n_jobs``, at most
    ``cpus``; 1 without a multirun record."""
    path = stage_dir / "jobs" / "multirun.yaml"
    if not path.exists():
        return 1
    n_jobs = OmegaConf.select(OmegaConf.load(path), "hydra.launcher.n_jobs", default=1)
    return max(1, min(int(n_jobs or 1), cpus))


def rollout_floor(
    stage_dir: Path, pattern: str, rates: Mapping[str, float], tick_s: float, cpus: int
) -> dict[str, Any] | None:
    """A rollout stage's floor: its rollouts' physics steps at their controllers'
    closed-loop rates, over the stage's cores; ``None`` without rollouts or rates."""
    paths = sorted(stage_dir.glob(pattern))
    if not paths or not rates:
        return None
    steps = rollout_steps(paths, tick_s)
    cores = launcher_cores(stage_dir, cpus)
    seconds, stand_ins = 0.0, {}
    for name, n in steps.items():
        rate, row = controller_rate(name, rates)
        seconds += n / rate
        if row != name:
            stand_ins[name] = row
    return {
        "floor_s": seconds / cores,
        "rollouts": len(paths),
        "simulated_s": sum(steps.values()) * tick_s,
        "cores": cores,
        "stand_ins": stand_ins,
    }


def training_floor(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """A training stage's floor: the summed ``floor_minutes`` of its groups'
    :func:`~sts_repro.bench.td3.training_targets` rows; ``None`` if one has none."""
    minutes = [r.get("floor_minutes") for r in rows]
    if not minutes or any(m is None for m in minutes):
        return None
    return {"floor_s": 60.0 * sum(minutes), "groups": len(rows)}


def judge(stage: str, wall_s: float | None, floor: Mapping[str, Any] | None) -> dict[str, Any]:
    """A row of the floor table: the stage's time, its floor, the ratio and whether it
    meets its target (``None`` for a stage without a floor or a time)."""
    target = STUDY_FLOOR_TARGET if stage == "uncertainty" else STAGE_FLOOR_TARGET
    floor_s = None if floor is None else float(floor["floor_s"])
    ratio = None if floor_s is None or wall_s is None or floor_s <= 0 else wall_s / floor_s
    return {
        "stage": stage,
        "wall_time_s": wall_s,
        "floor_s": floor_s,
        "floor_ratio": ratio,
        "target": None if floor_s is None else target,
        "meets_target": None if ratio is None else ratio <= target,
        **({} if floor is None else {k: v for k, v in floor.items() if k != "floor_s"}),
    }


def stage_floors(
    artifacts_dir: Path,
    closed_loop_rows: Sequence[Mapping[str, Any]],
    training_rows: Mapping[str, Sequence[Mapping[str, Any]]],
    tick_s: float,
    cpus: int,
) -> list[dict[str, Any]]:
    """One :func:`judge` row per stage of the last ``make reproduce`` that has a time.

    ``closed_loop_rows``: the benchmark's closed-loop rows (``controller``,
    ``steps_per_s``); ``training_rows``: ``{stage: training_targets rows}`` of the
    training stages; ``tick_s``: the physics time step.
    """
    rates = {str(r["controller"]): float(r["steps_per_s"]) for r in closed_loop_rows}
    rows = []
    for stage, timed in stage_times(artifacts_dir).items():
        floor = None
        if stage in ROLLOUT_FILES:
            folder, pattern = ROLLOUT_FILES[stage]
            floor = rollout_floor(artifacts_dir / folder, pattern, rates, tick_s, cpus)
        elif stage in TRAINING_DIRS:
            floor = training_floor(training_rows.get(stage) or [])
        row = judge(stage, timed["wall_time_s"], floor)
        row["time_source"] = timed["source"]
        rows.append(row)
    return rows
