"""The train stage: the TD3 gain scheduler of every seed, trained in one process, and each
seed's artifacts.

Writes ``<train.out_dir>/checkpoint.pt`` (every seed's state, during the run) and, per
seed under ``<train.out_dir>/seed_<k>/`` (``artifacts/training/seed_<k>/``):
``policy.pt`` (actor state dict) and ``policy.json``, ``training_curve.csv``,
``fig14_training.{png,pdf}``, ``training_summary.json``, and, with ``logging.enabled``,
``<paths.rerun_dir>/<train.recording_name>_seed_<k>.rrd``; and
``<train.out_dir>/reward_shares.csv``:
each reward term's share of every agent's cost over one episode at the nominal gains
(policy ``nominal``, every action 0) and under each seed's trained policy
(:func:`~sts_repro.rl.env.episode_reward_shares`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from omegaconf import OmegaConf

from sts_repro.artifacts import write_csv, write_json
from sts_repro.joints import JOINTS
from sts_repro.logging.blueprints import training_blueprint
from sts_repro.logging.recording import recording
from sts_repro.logging.training import log_training_episodes, log_training_steps
from sts_repro.model.population import sample_population
from sts_repro.reference.trajectory import Reference
from sts_repro.report.figures import training_figure
from sts_repro.rl.checkpoint import TrainingError, TrainingProgress, save_policy
from sts_repro.rl.env import (
    ACTION_DIM,
    N_AGENTS,
    REWARD_TERMS,
    GainEnvSettings,
    SitToStandGainEnv,
    episode_reward_shares,
    make_gain_env,
)
from sts_repro.rl.policy import load_policy
from sts_repro.rl.seed_group import TrainedSeed, curve_frame
from sts_repro.rl.train_settings import TrainSettings
from sts_repro.rl.training import train
from sts_repro.runs.subject import build_reference, value_overrides

logger = logging.getLogger(__name__)


def run(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Train every seed of ``train.seeds``; write each seed's artifacts.

    Returns
    -------
    dict with ``seeds`` (seed -> ``curve`` (DataFrame), ``summary`` (what its
    ``training_summary.json`` holds), ``out_dir`` and ``outputs`` (paths)) and ``out_dir``.
    """
    # Adam's moments of a unit whose gradient is zero (a dead ReLU) decay by beta per update
    # through float32's denormal range (below 1.2e-38), where x86 arithmetic is slow: after
    # 50,000 updates about a quarter of the moments were denormal and the 5-seed update
    # took 20.3-20.8 ms against 17.5 ms with them flushed to zero. OpenMP worker threads
    # inherit the flag only if it is set before torch first starts them, so it is set
    # before anything else; the five policies came out bit for bit the same as without it.
    # Unset afterwards for the calling thread (a test process goes on with other work).
    torch.set_flush_denormal(True)
    try:
        return _train_and_write(cfg)
    finally:
        torch.set_flush_denormal(False)


def _train_and_write(cfg: Mapping[str, Any]) -> dict[str, Any]:
    settings = TrainSettings.from_config(cfg)
    subjects = population_subjects(cfg)
    nominal_env = make_gain_env(cfg)  # for the reward shares; checks the reference first
    previous_threads = torch.get_num_threads()  # the loop's governor sets its own
    try:
        trained = train(cfg, settings, subjects)
    finally:
        torch.set_num_threads(previous_threads)
    env_settings = GainEnvSettings.from_config(cfg["env"]).to_dict()
    seeds = {t.seed: _write_seed(cfg, settings, t, env_settings) for t in trained}
    policies = {f"seed_{k}": seed["outputs"]["policy"] for k, seed in seeds.items()}
    shares = reward_shares(nominal_env, policies)
    write_csv(settings.out_dir / "reward_shares.csv", shares)
    return {"seeds": seeds, "out_dir": settings.out_dir, "reward_shares": shares}


RANDOMIZE = ("none", "population")
"""``train.randomize``: every episode on ``plant`` (the paper), or each on a subject drawn
from ``train.population`` (:mod:`sts_repro.rl.randomize`)."""


def population_subjects(cfg: Mapping[str, Any]) -> list[tuple[dict, Reference]] | None:
    """``train.randomize=population``: per subject of ``train.population`` its ``plant``
    node (:meth:`~sts_repro.model.population.Subject.plant_overrides` on ``cfg.plant``)
    and its reference (``cfg.reference`` built on that plant, cut to ``env.duration_s``),
    as the uncertainty study builds them; ``None`` for ``train.randomize=none``.

    Raises
    ------
    TrainingError
        For an unknown ``train.randomize`` or a population run without a ``reference``.
    """
    randomize = cfg["train"]["randomize"]
    if randomize not in RANDOMIZE:
        raise TrainingError(f"train.randomize={randomize!r}: expected one of {RANDOMIZE}")
    if randomize == "none":
        return None
    if cfg.get("reference") is None:
        raise TrainingError(
            "train.randomize=population needs a `reference` config to build each subject's "
            "reference (conf/train_population.yaml has one)"
        )
    subjects = []
    for subject in sample_population(cfg["train"]["population"], where="train.population"):
        with value_overrides(cfg, subject.plant_overrides(cfg["plant"])):
            plant = OmegaConf.to_container(cfg["plant"], resolve=True)
            reference, _ = build_reference(cfg)
        try:
            reference = reference.head(cfg["env"]["duration_s"])
        except ValueError as error:
            raise TrainingError(f"env.{error}") from None
        subjects.append((plant, reference))
    logger.info(
        "[train] domain randomisation over %d subjects of train.population (seed %d)",
        len(subjects),
        cfg["train"]["population"]["seed"],
    )
    return subjects


REWARD_SHARE_COLUMNS = ("policy", "joint", "term", "share")


def reward_shares(env: SitToStandGainEnv, policies: Mapping[str, Path]) -> pd.DataFrame:
    """``reward_shares.csv``: per policy (``nominal``, then each ``policies`` name ->
    ``policy.pt``), joint and term (:data:`~sts_repro.rl.env.REWARD_TERMS`), the term's
    share of the agent's weighted cost over one whole episode of ``env`` (the nominal
    subject's)."""
    actors = {"nominal": lambda obs: np.zeros((N_AGENTS, ACTION_DIM))}
    for name, path in policies.items():
        actors[name] = load_policy(path)[0].act
    rows = []
    for name, act in actors.items():
        share = episode_reward_shares(env, act)
        for j, joint in enumerate(JOINTS):
            for i, term in enumerate(REWARD_TERMS):
                rows.append({"policy": name, "joint": joint, "term": term, "share": share[i, j]})
    return pd.DataFrame(rows, columns=list(REWARD_SHARE_COLUMNS))


def training_summary(trained: TrainedSeed, settings: TrainSettings) -> dict[str, Any]:
    """``training_summary.json``: the seed's budget and outcome, and what its training
    cost. Times are those of the group it trained in (one process, every seed of the
    group at once): ``wall_time_s`` and ``cpu_time_s`` of the training loop,
    ``cpu_utilisation`` their ratio (2.0 = both cores of a 2-core machine busy, OpenMP
    threads waiting for work included), ``ms_per_update`` one update of the whole group,
    ``ms_per_seed_update`` that over the group's seeds; ``torch_threads`` the counts the
    run chose among and ``steps_at_torch_threads`` how many updating agent steps ran at
    each (:mod:`sts_repro.rl.thread_governor`)."""
    progress = trained.progress
    steps, n_updates, timing = progress.step_log.n, progress.n_updates, progress.timing_s
    group_updates_ms = 1e3 * timing["update_s"] / n_updates if n_updates else None
    return {
        "seed": trained.seed,
        "group": list(trained.group),
        "episodes": settings.episodes,
        "agent_steps": steps,
        "updates": n_updates,
        "unsafe_episodes": int(progress.episode_unsafe.sum()),
        "wall_time_s": progress.elapsed_s,
        "cpu_time_s": progress.cpu_s,
        "cpu_utilisation": progress.cpu_s / progress.elapsed_s if progress.elapsed_s else None,
        "timing_s": timing,
        "env_ms_per_agent_step": 1e3 * timing["env_s"] / steps if steps else None,
        "ms_per_update": group_updates_ms,
        "ms_per_seed_update": None
        if group_updates_ms is None
        else group_updates_ms / len(trained.group),
        "torch_threads": list(settings.torch_threads),
        # Of this process's agent steps that updated (a resumed run's earlier ones not).
        "steps_at_torch_threads": {str(n): k for n, k in sorted(trained.steps_at_threads.items())},
        "final_noise_std": trained.final_noise_std,
    }


def _write_seed(
    cfg: Mapping[str, Any],
    settings: TrainSettings,
    trained: TrainedSeed,
    env_settings: Mapping[str, Any],
) -> dict[str, Any]:
    progress, out_dir = trained.progress, settings.seed_dir(trained.seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    curve = curve_frame(progress.episode_rewards, settings.average_window)
    write_csv(out_dir / "training_curve.csv", curve)
    outputs = {
        "policy": save_policy(out_dir, trained.actor_state, trained.seed, cfg, env_settings),
        "curve": out_dir / "training_curve.csv",
        "figure": training_figure({trained.seed: curve}, out_dir / "fig14_training"),
    }
    summary = training_summary(trained, settings)
    write_json(out_dir / "training_summary.json", summary)
    if cfg["logging"]["enabled"]:
        outputs["recording"] = write_recording(recording_path(cfg, trained.seed), progress)
    timing = progress.timing_s
    logger.info(
        "[train seed %d] %d agent steps, %d updates in %.1f s beside seeds %s "
        "(env %.1f s, updates %.1f s, acting %.1f s; CPU %.0f %%)",
        trained.seed,
        progress.step_log.n,
        progress.n_updates,
        progress.elapsed_s,
        ", ".join(str(s) for s in trained.group),
        timing["env_s"],
        timing["update_s"],
        timing["act_s"],
        100 * (summary["cpu_utilisation"] or 0.0),
    )
    return {"curve": curve, "summary": summary, "out_dir": out_dir, "outputs": outputs}


def recording_path(cfg: Mapping[str, Any], seed: int) -> Path:
    """Seed ``seed``'s recording: ``<paths.rerun_dir>/<train.recording_name>_seed_<k>.rrd``."""
    name = str(cfg["train"]["recording_name"])
    return Path(str(cfg["paths"]["rerun_dir"])) / f"{name}_seed_{seed}.rrd"


def write_recording(path: Path, progress: TrainingProgress) -> Path:
    """The run's rerun recording: every agent step's series and every episode's return."""
    episodes = len(progress.episode_rewards)
    with recording(path, blueprint=training_blueprint()) as rec:
        log_training_steps(rec, np.arange(progress.step_log.n), progress.step_log.series())
        log_training_episodes(
            rec,
            np.arange(1, episodes + 1),
            {"return": progress.episode_rewards},
            agent_step=progress.episode_end_step,
        )
    return path
