"""Training beside a busy core: a short run of the training loop on an idle machine and
beside a busy loop this benchmark starts and stops itself, for the train stage's thread
choice (``train.torch_threads``, :mod:`sts_repro.rl.thread_governor`) and for each of its
counts held fixed.

Why. Two torch threads are the faster choice on an idle 2-core machine, but beside one
other busy process they ran 11x slower (an OpenMP thread waiting at a barrier for the
other, which the scheduler parked behind the other process); the governor is to keep an
update within :data:`CO_LOAD_TARGET` of its idle time there, and idle to be no slower than
two threads held fixed (:data:`IDLE_TARGET`).

The busy loop is one pure-Python process spinning at ``nice -n 19`` in its own session
(:func:`busy_core`), as the co-load that showed the collapse (a single-threaded niced test
run from another terminal). All times are wall-clock: the waiting is what is measured.
"""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from sts_repro.rl.env import make_gain_env
from sts_repro.rl.train_settings import TrainSettings
from sts_repro.rl.training import train

CO_LOAD_TARGET = 2.0
"""Beside a busy core, a training update at most this many times its idle time."""

IDLE_TARGET = 1.05
"""Idle, the thread choice's update at most this many times two fixed threads' (no slower;
the 5 % is the spread of back-to-back idle runs)."""

WARM_UP_UPDATES = 50
"""Updates of the discarded probe before the measured ones."""

BUSY_LOOP = (sys.executable, "-c", "while True: pass")
"""The co-load: one core's worth of pure-Python spinning ..."""

BUSY_LOOP_NICENESS = 19
"""... at the lowest priority, as ``nice -n 19``."""


@contextlib.contextmanager
def busy_core(command: Sequence[str] = BUSY_LOOP) -> Iterator[subprocess.Popen]:
    """Run ``command`` (one busy core) at :data:`BUSY_LOOP_NICENESS` for the duration of the
    block; it is killed after.

    It runs in a session of its own, as a job started from another terminal does: where
    Linux groups the CPU by session (autogroup scheduling,
    ``/proc/sys/kernel/sched_autogroup_enabled``), its niceness then counts only inside
    that session and it takes a core's share beside the benchmark, the case that slowed
    training 11x. A child in the benchmark's own session would yield at ``nice 19``."""
    process = subprocess.Popen(list(command), stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        os.setpriority(os.PRIO_PROCESS, process.pid, BUSY_LOOP_NICENESS)
        yield process
    finally:
        process.kill()
        process.wait()


def probe_config(
    train_cfg: Mapping[str, Any], updates: int, threads: Sequence[int], out_dir: Path
) -> DictConfig:
    """The train config of one probe: the configured seeds, fresh (no resume) into
    ``out_dir`` at ``threads``, learning from the first full mini-batch on, for at least
    ``updates`` updates (one per agent step) in as few episodes as the env's length
    allows, the storage just large enough, one checkpoint at the end."""
    batch = int(train_cfg["td3"]["batch_size"])
    steps = batch + updates - 1  # the first update at the batch-th agent step
    episode_steps = make_gain_env(train_cfg).max_steps
    episodes = math.ceil(steps / episode_steps)
    td3 = {"learning_starts": batch, "updates_per_step": 1, "init_random_frames": 0}
    td3["buffer_size"] = episodes * math.ceil(steps / episodes)
    node = {
        "episodes": episodes,
        "max_episode_steps": math.ceil(steps / episodes),
        "checkpoint_every": episodes,
        "resume": False,
        "torch_threads": list(threads),
        "out_dir": str(out_dir),
    }
    cfg = OmegaConf.merge(train_cfg, {"train": node, "td3": td3})
    OmegaConf.update(cfg, "logging.enabled", False)
    return cfg


def training_probe(train_cfg: Mapping[str, Any], updates: int, threads: Sequence[int]) -> dict:
    """One short training run (:func:`probe_config`): wall ms per update (the loop's
    update time over its updates) and per agent step that updates (acting, env stepping
    and storing per agent step, plus that update), and how many updating steps ran at
    each thread count."""
    with tempfile.TemporaryDirectory(prefix="co_load_") as tmp:
        cfg = probe_config(train_cfg, updates, threads, Path(tmp))
        settings = TrainSettings.from_config(cfg)
        previous = torch.get_num_threads()
        try:
            trained = train(cfg, settings)
        finally:
            torch.set_num_threads(previous)
    first = trained[0]
    progress, timing = first.progress, first.progress.timing_s
    ms_per_update = 1e3 * timing["update_s"] / progress.n_updates
    ms_per_step = (
        1e3 * (timing["act_s"] + timing["env_s"] + timing["buffer_s"]) / progress.step_log.n
    )
    return {
        "ms_per_update": ms_per_update,
        "ms_per_agent_step": ms_per_step + ms_per_update,
        "updates": progress.n_updates,
        "steps_at_torch_threads": {str(n): k for n, k in sorted(first.steps_at_threads.items())},
    }


def co_load_benchmark(train_cfg: Mapping[str, Any], updates: int) -> dict[str, Any]:
    """The training probe of the configured thread choice and of each of its counts alone,
    each idle and right after beside a busy core (:func:`busy_core`).

    Returns
    -------
    dict
        ``{"updates", "seeds", "rows": [{"torch_threads", "idle", "co_load",
        "slowdown"}, ...], "co_load_slowdown", "co_load_target", "meets_co_load_target",
        "idle_ratio_to_two_threads", "idle_target", "meets_idle_target",
        "load_average_1min"}``: ``idle`` and ``co_load`` are :func:`training_probe`
        results, ``slowdown`` the ratio of their ``ms_per_update``; the verdicts are of the
        first row (the configured choice); ``idle_ratio_to_two_threads`` is its idle update
        over that of two fixed threads (``None`` without a two-thread row). The load
        average is taken before the first probe (other processes than the busy loop).
    """
    choice = [int(n) for n in train_cfg["train"]["torch_threads"]]
    variants = [choice] + ([[n] for n in choice] if len(choice) > 1 else [])
    load = os.getloadavg()[0]
    # Discarded: the process's first training pays one-time costs (torch's first
    # allocations, the env's compiled kernels loaded from numba's cache) that would fall
    # on whichever row ran first.
    training_probe(train_cfg, min(updates, WARM_UP_UPDATES), choice)
    rows = []
    for threads in variants:  # each count's pair back to back: the ratio within a pair
        idle = training_probe(train_cfg, updates, threads)
        with busy_core():
            loaded = training_probe(train_cfg, updates, threads)
        slowdown = loaded["ms_per_update"] / idle["ms_per_update"]
        rows.append(
            {"torch_threads": threads, "idle": idle, "co_load": loaded, "slowdown": slowdown}
        )
    two = next((r for r in rows if r["torch_threads"] == [2]), None)
    idle_ratio = (
        None if two is None else rows[0]["idle"]["ms_per_update"] / two["idle"]["ms_per_update"]
    )
    return {
        "updates": updates,
        "seeds": list(train_cfg["train"]["seeds"]),
        "rows": rows,
        "co_load_slowdown": rows[0]["slowdown"],
        "co_load_target": CO_LOAD_TARGET,
        "meets_co_load_target": rows[0]["slowdown"] <= CO_LOAD_TARGET,
        "idle_ratio_to_two_threads": idle_ratio,
        "idle_target": IDLE_TARGET,
        "meets_idle_target": None if idle_ratio is None else idle_ratio <= IDLE_TARGET,
        "load_average_1min": load,
    }


def main_thread_count(run: Mapping[str, Any]) -> int:
    """The torch thread count most of a training run's updating steps ran at (its
    summary's ``steps_at_torch_threads``; a summary of fixed threads: its
    ``torch_threads``; 0: unknown)."""
    steps = run.get("steps_at_torch_threads")
    if steps:
        return int(max(steps, key=steps.get))
    threads = run.get("torch_threads")
    return int(threads) if isinstance(threads, int) else 0
