"""The bookkeeping of the seeds that train as one group: which checkpointed seeds resume and
in which lockstep group, each seed's record, checkpoint entry and result, the group's
clock, the run's progress bar and log lines, and the training curve.

The training loop that drives a group is :mod:`sts_repro.rl.training`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from sts_repro.controllers.schedule import gain_scale_from_action
from sts_repro.joints import JOINTS
from sts_repro.rl.agents import build_td3
from sts_repro.rl.checkpoint import (
    TIMING_KEYS,
    TrainingError,
    TrainingProgress,
    config_fingerprint,
)
from sts_repro.rl.env import ACTION_DIM, N_AGENTS, OBS_DIM, make_gain_env
from sts_repro.rl.randomize import subject_sampled_env
from sts_repro.rl.replay import SeedGroupReplay
from sts_repro.rl.thread_governor import ThreadGovernor
from sts_repro.rl.train_settings import TrainSettings, UpdateSettings

CURVE_COLUMNS = ("episode", "joint", "reward", "average_reward")
"""Columns of ``training_curve.csv`` (one row per episode and joint)."""

logger = logging.getLogger(__name__)


@dataclass
class TrainedSeed:
    """One seed's result, what the stage writes: its record, its actor (``policy.pt``),
    the exploration std it ended with, the seeds it trained beside and, of this process's
    agent steps that updated, how many ran at each torch thread count."""

    seed: int
    progress: TrainingProgress
    actor_state: dict[str, torch.Tensor]
    final_noise_std: float
    group: tuple[int, ...]
    steps_at_threads: dict[int, int]


def resumable_states(
    cfg: Mapping[str, Any], settings: TrainSettings, saved: dict[int, Any], ckpt_path: Path
) -> dict[int, Any]:
    """The checkpoint entries of ``settings.seeds`` that resume, taken out of ``saved``
    (which keeps the seeds this run does not train); a seed whose entry was written for
    another config or code starts afresh."""
    resumed = {}
    for seed in settings.seeds:
        state = saved.pop(seed, None)
        if state is None:
            continue
        if state.get("fingerprint") != config_fingerprint(cfg, seed):
            logger.warning(
                "[train seed %d] its state in %s was written for another config or code "
                "(td3/env/controller/plant/seed/reference/source): starting afresh",
                seed,
                ckpt_path,
            )
            continue
        done = int(state["progress"]["episodes_done"])
        if done > settings.episodes:
            raise TrainingError(
                f"{ckpt_path}: seed {seed} has {done} episodes, more than "
                f"train.episodes={settings.episodes}"
            )
        resumed[seed] = state
        logger.info("[train seed %d] resumed from %s after episode %d", seed, ckpt_path, done)
    return resumed


def lockstep_seeds(seeds: Sequence[int], resumed: Mapping[int, Any]) -> list[list[int]]:
    """``seeds`` grouped by the agent step they resume at (0 for a fresh seed): only seeds
    at one step can update in lockstep."""
    by_step: dict[int, list[int]] = {}
    for seed in seeds:
        steps = resumed[seed]["progress"]["step_log"]["n"] if seed in resumed else 0
        by_step.setdefault(int(steps), []).append(seed)
    return list(by_step.values())


class GroupClock:
    """Wall time, process CPU time and per-part timing of a group's loop, added to what
    each seed had before (a resumed run's earlier parts)."""

    def __init__(self, progress: Sequence[TrainingProgress]) -> None:
        self.timing = dict.fromkeys(TIMING_KEYS, 0.0)
        self.before = [(p.elapsed_s, p.cpu_s, dict(p.timing_s)) for p in progress]
        self.started, self.cpu_started = time.perf_counter(), time.process_time()

    def record(self, i: int, progress: TrainingProgress) -> None:
        """Bring seed ``i``'s record up to now."""
        elapsed, cpu, timing = self.before[i]
        progress.elapsed_s = elapsed + time.perf_counter() - self.started
        progress.cpu_s = cpu + time.process_time() - self.cpu_started
        progress.timing_s = {k: timing[k] + self.timing[k] for k in TIMING_KEYS}


class SeedGroup:
    """The seeds that train in lockstep: their envs, the agent group, the replay storage,
    each seed's record and, once it has done its episodes, its result."""

    def __init__(
        self,
        cfg: Mapping[str, Any],
        settings: TrainSettings,
        seeds: Sequence[int],
        states: Sequence[Mapping[str, Any] | None],
        subjects: Sequence[tuple[Mapping[str, Any], Any]] | None = None,
    ) -> None:
        self.settings, self.seeds = settings, tuple(seeds)
        if subjects is None:
            self.envs = [make_gain_env(cfg) for _ in seeds]
        else:
            self.envs = [subject_sampled_env(cfg, subjects, seed) for seed in seeds]
        env = self.envs[0]
        self.max_steps = env.max_steps
        if settings.max_episode_steps is not None:
            self.max_steps = min(self.max_steps, settings.max_episode_steps)
        update = self.update_settings = UpdateSettings.from_config(cfg["td3"], self.max_steps)
        self.agents = build_td3(cfg["td3"], seeds, N_AGENTS, OBS_DIM, ACTION_DIM)
        self.replay = SeedGroupReplay(update.buffer_size, len(seeds), N_AGENTS, OBS_DIM, ACTION_DIM)
        self.progress = [
            TrainingProgress.empty(settings.episodes, self.max_steps, N_AGENTS) for _ in seeds
        ]
        self.fingerprints = [config_fingerprint(cfg, s) for s in seeds]
        if states[0] is not None:  # a group is all resumed seeds or all fresh ones
            self.agents.load_seed_state_dicts([s["agents"] for s in states])
            self.replay.load_seed_state_dicts([s["replay"] for s in states])
            for progress, state in zip(self.progress, states, strict=True):
                progress.load_state_dict(state["progress"])
        self.finished: dict[int, TrainedSeed] = {}
        self.clock: GroupClock  # started by start_episodes
        self.threads: ThreadGovernor  # likewise

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)

    def running(self) -> list[int]:
        """The indices of the seeds that have not done their episodes."""
        return [i for i in range(self.n_seeds) if i not in self.finished]

    def seed_state(self, i: int) -> dict[str, Any]:
        """Seed ``i``'s checkpoint entry."""
        return {
            "fingerprint": self.fingerprints[i],
            "agents": self.agents.seed_state_dict(i),
            "replay": self.replay.seed_state_dict(i),
            "progress": self.progress[i].state_dict(),
        }

    def start_episodes(self) -> np.ndarray:
        """Reset every seed's env, replay the steps of its episode in progress (if any) and
        start the group's clock and its torch thread governor; the observations
        ``(n_seeds, n_agents, obs_dim)``."""
        obs = np.stack([self._start_episode(i) for i in range(self.n_seeds)])
        self.clock = GroupClock(self.progress)
        self.threads = ThreadGovernor(self.settings.torch_threads)
        return obs

    def _start_episode(self, i: int) -> np.ndarray:
        env, progress = self.envs[i], self.progress[i]
        obs = env.reset_arrays(progress.episodes_done)
        if progress.episode_steps == 0:
            return obs
        for action in self.replay.last_actions(i, progress.episode_steps):
            obs, _, _ = env.step_arrays(action)
        if not np.array_equal(obs, self.replay.last_next_observation(i)):
            raise TrainingError(
                f"seed {self.seeds[i]}: replaying the episode in progress from the "
                "checkpoint did not reproduce its state"
            )
        return obs

    def record_step(
        self,
        i: int,
        reward: np.ndarray,
        sigma: float,
        action: np.ndarray,
        loss_q: list[float] | None,
        loss_a: list[float] | None,
        terminated: bool,
    ) -> bool:
        """Add one agent step to seed ``i``'s record; whether its episode has ended."""
        p = self.progress[i]
        p.step_log.append(
            reward,
            sigma,
            gain_scale_from_action(action),
            None if loss_q is None else loss_q[i],
            None if loss_a is None else loss_a[i],
        )
        if loss_q is not None:
            p.n_updates += self.update_settings.updates_per_step
        p.episode_return += reward
        p.episode_steps += 1
        return bool(terminated or p.episode_steps == self.max_steps)

    def finish(self, i: int, states: dict[int, Any]) -> None:
        """Take seed ``i``'s result and its last checkpoint entry (into ``states``)."""
        self.clock.record(i, self.progress[i])
        self.finished[i] = TrainedSeed(
            self.seeds[i],
            self.progress[i],
            self.agents.actor_state_dict(i),
            float(self.agents.noise.sigma),
            self.seeds,
            dict(self.threads.steps_at),
        )
        states[self.seeds[i]] = self.seed_state(i)

    def log_episode(self, i: int, sigma: float) -> None:
        """Seed ``i``'s last episode, at DEBUG (the run's INFO lines: :class:`RunReport`)."""
        p = self.progress[i]
        ret = p.episode_rewards[p.episodes_done - 1]
        logger.debug(
            "[train seed %d] episode %3d/%d  reward %s  sigma %.3f  steps %d  elapsed %7.1f s%s",
            self.seeds[i],
            p.episodes_done,
            self.settings.episodes,
            "  ".join(f"{j} {ret[n]:9.2f}" for n, j in enumerate(JOINTS)),
            sigma,
            p.step_log.n,
            p.elapsed_s,
            "  UNSAFE" if p.episode_unsafe[p.episodes_done - 1] else "",
        )


class RunReport:
    """The run's progress over the episodes of all its seeds: one tqdm bar on stderr with
    the time remaining (off when stderr is not a terminal), and one INFO line per
    ``train.log_every_episodes`` episodes and after the last.

    A line gives the episodes done, the mean reward per joint of the episodes since the
    previous line, how many of them were unsafe, the exploration std and the wall time.
    """

    def __init__(self, settings: TrainSettings, groups: Sequence[SeedGroup]) -> None:
        self.every = settings.log_every_episodes
        self.total = settings.episodes * len(settings.seeds)
        self.done = sum(p.episodes_done for g in groups for p in g.progress)
        self.rewards: list[np.ndarray] = []
        self.unsafe = 0
        self.started = time.perf_counter()
        self.bar = tqdm(
            total=self.total, initial=self.done, unit="episode", desc="train", disable=None
        )

    def episode_done(self, progress: TrainingProgress, sigma: float) -> None:
        """Count the episode ``progress`` has just ended; log a line when one is due."""
        self.done += 1
        self.bar.update(1)
        self.rewards.append(progress.episode_rewards[progress.episodes_done - 1])
        self.unsafe += bool(progress.episode_unsafe[progress.episodes_done - 1])
        if self.done % self.every and self.done < self.total:
            return
        mean = np.mean(self.rewards, axis=0)
        logger.info(
            "[train] episode %d/%d  mean reward of the last %d: %s  unsafe %d  sigma %.3f  "
            "elapsed %7.1f s",
            self.done,
            self.total,
            len(self.rewards),
            "  ".join(f"{j} {mean[n]:9.2f}" for n, j in enumerate(JOINTS)),
            self.unsafe,
            sigma,
            time.perf_counter() - self.started,
        )
        self.rewards, self.unsafe = [], 0

    def close(self) -> None:
        self.bar.close()


def moving_average(values: Sequence[float], window: int) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    x = np.asarray(values, dtype=float)
    c = np.concatenate([[0.0], np.cumsum(x)])
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def curve_frame(episode_rewards: np.ndarray, window: int) -> pd.DataFrame:
    """``training_curve.csv`` rows: ``episode`` (1-based), ``joint``, ``reward`` (the
    episode's summed reward of that joint's agent), ``average_reward`` (its moving mean
    over ``window`` episodes)."""
    rows = []
    n = episode_rewards.shape[0]
    for j, joint in enumerate(JOINTS):
        avg = moving_average(episode_rewards[:, j], window)
        for e in range(n):
            rows.append(
                {
                    "episode": e + 1,
                    "joint": joint,
                    "reward": float(episode_rewards[e, j]),
                    "average_reward": float(avg[e]),
                }
            )
    return pd.DataFrame(rows, columns=list(CURVE_COLUMNS))
