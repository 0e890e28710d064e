"""`make bench`: the closed loop's speed against raw MuJoCo, what each controller costs per
1 kHz tick, TD3 training throughput, and the wall time of every stage.

This is a benchmark, not a test: its figures depend on the machine and on whatever else
runs on it. To keep them comparable within one run, every measurement is repeated
``repeats`` times in interleaved order (raw physics, then every controller, then again;
a first, discarded round warms up), each figure is the median over the repeats, and each
ratio is taken within a repeat (closed loop over the raw rate measured just before it)
before its median is taken, so load from other processes hits numerator and denominator
alike. Times are this process's CPU time by default (``bench.clock=process``; ``wall``
for elapsed time), which on a shared machine measures what the code costs rather than
how long it waited for a core.

- :mod:`sts_repro.bench.raw`: raw ``mj_step`` rates from a held posture;
- :mod:`sts_repro.bench.closed_loop`: closed-loop rates, where a tick's time goes, and
  each controller's cost per call;
- :mod:`sts_repro.bench.td3`: TD3 env frames per second, update times beside plain
  batched PyTorch, and the last training run against its targets;
- :mod:`sts_repro.bench.co_load`: a short training run idle and beside a busy core;
- :mod:`sts_repro.bench.context`: the machine, the last training runs, stage wall times;
- :mod:`sts_repro.bench.floors`: every stage of the last ``make reproduce`` against its
  floor;
- :mod:`sts_repro.bench.markdown`: ``BENCH.md``.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sts_repro.artifacts import write_json, write_text
from sts_repro.bench.closed_loop import closed_loop_section, controller_cases
from sts_repro.bench.co_load import co_load_benchmark
from sts_repro.bench.context import last_training_runs, machine_info, stage_wall_times
from sts_repro.bench.floors import stage_floors
from sts_repro.bench.markdown import render_markdown
from sts_repro.bench.raw import held_posture, raw_benchmark
from sts_repro.bench.settings import BenchError, BenchSettings
from sts_repro.bench.td3 import td3_benchmark, training_targets
from sts_repro.reference.io import load_reference
from sts_repro.reference.trajectory import Reference
from sts_repro.rl.thread_governor import use_torch_threads
from sts_repro.task import SitToStandPhysics

logger = logging.getLogger(__name__)


def load_bench_reference(evaluation: Mapping[str, Any]) -> Reference:
    """The reference artifact ``evaluation.reference_path``, its first
    ``evaluation.duration_s`` seconds."""
    path = Path(str(evaluation["reference_path"]))
    if not path.exists():
        raise BenchError(f"{path}: reference artifact not found (run `make reference`)")
    try:
        return load_reference(path).head(evaluation.get("duration_s"))
    except ValueError as err:
        raise BenchError(f"evaluation.{err}") from None


def run(cfg: Mapping, train_cfg: Mapping | None = None) -> dict[str, Any]:
    """Run every benchmark, write ``bench.json`` and ``BENCH.md`` to ``paths.bench_dir``.

    Parameters
    ----------
    cfg : the composed ``bench`` config (``plant``, ``paths``, ``controllers``,
        ``evaluation``, ``bench``).
    train_cfg : the composed ``train`` config (TD3 and env settings) for the TD3
        benchmarks and an untrained actor; ``None`` skips what needs it.

    Returns
    -------
    dict
        What ``bench.json`` holds: ``machine``, ``settings``, ``raw``, ``closed_loop``,
        ``td3`` and ``co_load`` (when run), ``td3_last_training``,
        ``td3_training_targets``, ``stages``, ``stage_floors``
        (:func:`~sts_repro.bench.floors.stage_floors`), ``floor_ratio`` (``{stage: time /
        floor}``), ``bench_wall_time_s``.
    """
    settings = BenchSettings.from_config(cfg["bench"])
    out_dir = Path(str(cfg["paths"]["bench_dir"]))
    artifacts_dir = Path(str(cfg["paths"]["artifacts_dir"]))
    evaluation = cfg["evaluation"]
    reference = load_bench_reference(evaluation)
    error_bound = np.deg2rad(float(evaluation["error_bound_deg"]))
    step_s = float(evaluation["control_timestep_s"])
    physics = SitToStandPhysics.from_config(cfg["plant"], reference.seated_posture_deg())
    result: dict[str, Any] = {"machine": machine_info(), "settings": settings.__dict__.copy()}
    result["settings"]["td3_threads"] = list(settings.td3_threads)
    result["settings"]["td3_seeds"] = list(settings.td3_seeds)
    started = time.perf_counter()

    # Raw physics at both postures (the seated one is measured again beside every closed
    # loop below; these standalone figures add the contact-free posture).
    # torch on one thread, as the stages that simulate run it: the bench's
    # OMP_WAIT_POLICY=ACTIVE (for the training probes below) would otherwise keep OpenMP's
    # worker spinning on the other core from the proposed controller's first actor call,
    # which the process clock counts (it halved every rate measured after it).
    previous_threads = torch.get_num_threads()
    use_torch_threads(1)
    try:
        postures = {k: held_posture(physics, k, settings.settle_s) for k in ("seated", "standing")}
        result["raw"] = raw_benchmark(physics, postures, settings)
        cases = controller_cases(cfg, physics, train_cfg, settings)
        result["closed_loop"] = closed_loop_section(
            physics, reference, cases, postures["seated"], settings, error_bound, step_s
        )
    finally:
        torch.set_num_threads(previous_threads)
    if settings.td3 and train_cfg is not None:
        result["td3"] = td3_benchmark(train_cfg, settings)
        if settings.co_load_updates > 0:
            result["co_load"] = co_load_benchmark(train_cfg, settings.co_load_updates)
    result["td3_last_training"] = last_training_runs(Path(str(cfg["paths"]["training_dir"])))
    result["td3_training_targets"] = training_targets(
        result["td3_last_training"], result.get("td3", {}).get("update")
    )
    result["stages"] = stage_wall_times(artifacts_dir)
    population_runs = last_training_runs(artifacts_dir / "training_population")
    result["stage_floors"] = stage_floors(
        artifacts_dir,
        result["closed_loop"]["rows"],
        {
            "train": result["td3_training_targets"],
            "train_population": training_targets(
                population_runs, result.get("td3", {}).get("update")
            ),
        },
        physics.timestep(),
        os.cpu_count() or 1,
    )
    result["floor_ratio"] = {r["stage"]: r["floor_ratio"] for r in result["stage_floors"]}
    result["bench_wall_time_s"] = time.perf_counter() - started

    markdown = render_markdown(result)
    write_json(out_dir / "bench.json", result)
    write_text(out_dir / "BENCH.md", markdown)
    logger.info("%s", markdown)
    return result
