r"""The tune stage: the best constant gain scales of RBF-MFAC, with TD3's budget and score.

The ablation ladder's control for learning a schedule (``rbf_mfac_tuned``): a schedule
that varies over the rise must beat the best constant one. The search is over the nine
factors ``s`` of ``k1, k2, K_r`` per joint type, each in ``[0.5, 1.5]`` (the TD3 action
range, Eqs. 27-29), held for a whole episode: the constant action ``u = 2 (s - 1)`` every
agent step. One trial is one episode of the TD3 training environment
(:class:`~sts_repro.rl.env.SitToStandGainEnv` built from the train stage's config: its
reference, its controller at the Table 5 gains, its reward), scored by the sum over the
three agents of their episode returns,

.. math:: J(s) = \sum_{j \in \{hip, knee, ankle\}} \sum_t r_{j,t}(s),

and ``tune.trials`` trials (default ``train.episodes``: TD3's 100) of Optuna's TPE
sampler, seeded by ``tune.seed``, maximise it. The first trials (within the budget) are
the uniform scales of ``tune.start_scales``, e.g. the nominal gains (1) and the top of
the range (1.5, the ablation's ``rbf_mfac_max``), so that the search's best is never
worse than those on its own score. An episode that ends on the unsafe
tracking bound is pruned, never a candidate: its shorter episode would cost less.

Writes ``<tune.out_dir>/best_scales.json`` (``{"scales": {k1: {hip, knee, ankle}, k2: ..,
k_r: ..}, "return": J, ...}``, read by ``controller.gain_scale``) and ``trials.csv``
(every trial's scales, return and state), each atomically.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import optuna
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from sts_repro.artifacts import write_csv, write_json
from sts_repro.controllers.schedule import GAIN_SCALE_RANGE, action_from_gain_scale
from sts_repro.joints import JOINTS
from sts_repro.rl.env import GAIN_NAMES, SitToStandGainEnv, make_gain_env

logger = logging.getLogger(__name__)


class TuneConfigError(ValueError):
    """A ``tune`` config value is invalid (one line)."""


def episode_return(env: SitToStandGainEnv, scale: np.ndarray) -> tuple[float, bool]:
    """The summed episode return of the three agents under the constant ``scale`` (3, 3),
    and whether the episode ended on the unsafe bound."""
    action = action_from_gain_scale(scale)
    env.reset_arrays()
    total, done = 0.0, False
    while not done:
        _, reward, done = env.step_arrays(action)
        total += float(np.sum(reward, dtype=np.float64))
    return total, env.unsafe


def trial_scale(trial: optuna.Trial) -> np.ndarray:
    """The (3, 3) scales a trial suggests: parameters ``<gain>_<joint>`` in the range."""
    lo, hi = GAIN_SCALE_RANGE
    return np.array(
        [
            [trial.suggest_float(f"{gain}_{joint}", lo, hi) for gain in GAIN_NAMES]
            for joint in JOINTS
        ]
    )


def scales_params(scale: np.ndarray) -> dict[str, float]:
    """The trial parameters ``<gain>_<joint>`` of a (3, 3) scale (the inverse of
    :func:`trial_scale`)."""
    return {
        f"{gain}_{joint}": float(scale[j, g])
        for j, joint in enumerate(JOINTS)
        for g, gain in enumerate(GAIN_NAMES)
    }


def scales_mapping(params: dict) -> dict:
    """``{k1: {hip, knee, ankle}, k2: .., k_r: ..}`` of a trial's parameters."""
    return {
        gain: {joint: float(params[f"{gain}_{joint}"]) for joint in JOINTS} for gain in GAIN_NAMES
    }


def run(cfg: DictConfig) -> dict:
    """Search the best constant gain scales; returns ``{"best": .., "trials": DataFrame}``."""
    trials = int(cfg.tune.trials)
    if trials < 1:
        raise TuneConfigError(f"tune.trials={trials} must be >= 1")
    lo, hi = GAIN_SCALE_RANGE
    for value in cfg.tune.start_scales:
        if not lo <= float(value) <= hi:
            raise TuneConfigError(f"tune.start_scales: {value} is outside [{lo}, {hi}]")
    started = time.perf_counter()
    env = make_gain_env(cfg)
    out_dir = Path(cfg.tune.out_dir)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="maximize", sampler=optuna.samplers.TPESampler(seed=int(cfg.tune.seed))
    )

    def objective(trial: optuna.Trial) -> float:
        value, unsafe = episode_return(env, trial_scale(trial))
        if unsafe:
            raise optuna.TrialPruned(f"unsafe tracking at trial {trial.number}")
        return value

    for value in cfg.tune.start_scales:
        study.enqueue_trial(scales_params(np.full((len(JOINTS), len(GAIN_NAMES)), float(value))))
    study.optimize(objective, n_trials=trials)
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        raise TuneConfigError(f"every one of the {trials} trials ended unsafe")
    best = study.best_trial
    table = pd.DataFrame(
        [
            {
                "trial": t.number,
                "state": t.state.name,
                "return": t.value,
                **{name: t.params[name] for name in sorted(t.params)},
            }
            for t in study.trials
        ]
    )
    search_s = time.perf_counter() - started
    best_scales = {
        "scales": scales_mapping(best.params),
        "return": float(best.value),
        "trial": best.number,
        "trials": trials,
        "sampler": f"optuna {optuna.__version__} TPESampler(seed={int(cfg.tune.seed)})",
        "reward": OmegaConf.to_container(cfg.env.reward, resolve=True),
        "reference_path": str(cfg.train.reference_path),
        "search_wall_time_s": search_s,
    }
    write_csv(out_dir / "trials.csv", table)
    path = write_json(out_dir / "best_scales.json", best_scales)
    logger.info(
        "tune: best return %.4f at trial %d of %d (%.1f s): %s",
        best.value,
        best.number,
        trials,
        search_s,
        best_scales["scales"],
    )
    return {"best": best_scales, "trials": table, "path": path}
