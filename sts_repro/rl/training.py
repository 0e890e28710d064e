r"""TD3 training of the gain-scheduling agents of several seeds at once: the loop, top to bottom.

The seeds (``train.seeds``, the proposed controller's) train in one process as one agent
group of ``K x 3`` agents (:mod:`sts_repro.rl.agent_group`), each seed with its own dm-control
task, its own random streams (:mod:`sts_repro.rl.seeds`) and its own column of the replay
storage (:class:`~sts_repro.rl.replay.SeedGroupReplay`). The seeds take their agent
steps in lockstep; per agent step ``t``:

1. act: every seed's :math:`a_t = \mathrm{clip}(\mu_\theta(s_t) + \sigma_t \epsilon, -1, 1)`
   in one call of the group's actor with
   :class:`~sts_repro.rl.noise.DecayingGaussianNoise`, then
   :math:`\sigma_{t+1} = \sigma_t (1 - d)`; for the first ``td3.init_random_frames``
   agent steps instead :math:`a_t \sim U[-1, 1]^{3 \times 3}` from the seed's
   exploration stream, sigma held (TorchRL's sota td3 warm-up; 0, the paper's, none);
2. step each seed's env 20 physics ticks; store every seed's
   :math:`(s_t, a_t, r_t, s_{t+1}, d_t)`;
3. once the storage holds ``learning_starts`` transitions (at least a mini-batch and
   the warm-up), ``updates_per_step`` TD3
   updates of the whole group on a mini-batch of every seed (:meth:`TD3Agents.update`:
   critics every update, actor and targets every ``policy_delay``-th);
4. a seed whose episode ended records it and resets its env; a seed that has done all
   its episodes is finished.

A seed's episode can end early (the unsafe-tracking bound), so the seeds can be in
different episodes; they still take the same number of agent steps and updates, which is
what lets one update serve them all (one Adam step count, one policy-delay phase, one
noise std). A finished seed's policy and record are taken when it finishes; it stays in
the group until the last seed finishes, its env no longer stepped and its further
updates discarded (the batched update has no per-seed switch).

**Groups.** Seeds that resume from the checkpoint at different agent steps (after the
seed list or ``train.episodes`` changed mid-training) cannot update in lockstep: they
train as separate groups, one after the other, each of seeds at one step. A fresh run is
one group.

**A lean loop, not a** ``Collector``. TorchRL's ``Collector`` yields batches of
``frames_per_batch`` frames; TD3 as in the paper updates after every agent step, so the
collector would run with ``frames_per_batch=1`` and pay its per-batch machinery (policy
call through its wrapper, ``step_mdp``, trajectory ids, a new TensorDict) 50,000 times.
The loop instead acts, stores and samples on numpy arrays (:mod:`sts_repro.rl.replay`)
and steps the envs on arrays (:meth:`SitToStandGainEnv.step_arrays`, the code path under
their TorchRL ``_step``); :func:`sts_repro.bench.td3.bench_env` measures both env paths.

**Checkpoints** (:mod:`sts_repro.rl.checkpoint`), whenever a seed completes a multiple of
``checkpoint_every`` episodes or finishes: every seed's state at that agent step. A
rerun resumes each seed after its last checkpoint and continues exactly as the
uninterrupted run would have; a seed that was in the middle of an episode replays that
episode's stored actions (the episodes are deterministic). A seed's state written for
another config or by other code is not resumed: that seed starts afresh. The stage's
artifacts (policy, curve, Fig. 14, recording) are written by :mod:`sts_repro.stages.train`.

**Threads.** After every agent step that updated, the group's
:class:`~sts_repro.rl.thread_governor.ThreadGovernor` counts it and, from timed blocks of
these steps, sets torch's thread count to the faster of ``train.torch_threads`` (two on an
idle 2-core machine, one beside a busy core); the count never changes the numbers.

**Bookkeeping** (each seed's record and result, the resumable seeds and their groups, the
clock, the progress bar and log lines, the curve) is :mod:`sts_repro.rl.seed_group`; the
settings the loop reads are :mod:`sts_repro.rl.train_settings`.

**Test hook** (off by default): with ``STS_REPRO_KILL_AT_CHECKPOINT=N`` in the
environment, the process sends itself ``SIGKILL`` right after writing its ``N``-th
checkpoint, so that a kill-and-resume test kills at a known point instead of racing the
trainer (``tests/test_kill_resume.py``).
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.contrib.logging import logging_redirect_tqdm

from sts_repro.rl.agent_group import TD3Agents
from sts_repro.rl.checkpoint import CHECKPOINT_FILE, load_checkpoint, save_checkpoint
from sts_repro.rl.env import ACTION_DIM, N_AGENTS, OBS_DIM
from sts_repro.rl.replay import ArrayActor, SeedGroupReplay
from sts_repro.rl.seed_group import (
    RunReport,
    SeedGroup,
    TrainedSeed,
    lockstep_seeds,
    resumable_states,
)
from sts_repro.rl.train_settings import TrainSettings, UpdateSettings

KILL_AT_CHECKPOINT_ENV = "STS_REPRO_KILL_AT_CHECKPOINT"
"""Environment variable of the test hook: ``SIGKILL`` after this process's N-th checkpoint."""


def train(
    cfg: Mapping[str, Any],
    settings: TrainSettings,
    subjects: Sequence[tuple[Mapping[str, Any], Any]] | None = None,
) -> list[TrainedSeed]:
    """Train every seed of ``settings.seeds``, checkpointing into ``settings.out_dir``.

    Parameters
    ----------
    cfg : the composed ``train`` config (``td3``, ``env``, ``controller``, ``plant``,
        ``train``).
    settings : its ``train`` node, parsed.
    subjects : ``train.randomize=population``: per subject its ``plant`` node and its
        reference; every episode then runs on a subject drawn for it
        (:class:`~sts_repro.rl.randomize.SubjectSampledGainEnv`). ``None``: every episode
        on ``cfg.plant`` and the reference artifact.

    Returns
    -------
    One :class:`TrainedSeed` per seed, in ``settings.seeds`` order.
    """
    ckpt_path = settings.out_dir / CHECKPOINT_FILE
    saved = load_checkpoint(ckpt_path) if settings.resume and ckpt_path.exists() else {}
    resumed = resumable_states(cfg, settings, saved, ckpt_path)
    # Building the groups validates the config: a refused run leaves no empty folder.
    groups = [
        SeedGroup(cfg, settings, seeds, [resumed.get(s) for s in seeds], subjects)
        for seeds in lockstep_seeds(settings.seeds, resumed)
    ]
    settings.out_dir.mkdir(parents=True, exist_ok=True)
    # Every seed's latest state; the file also keeps the seeds this run does not train.
    states: dict[int, Any] = {**saved, **resumed}
    report = RunReport(settings, groups)
    try:
        with logging_redirect_tqdm():  # log lines above the bar, not through it
            trained = {r.seed: r for g in groups for r in run_group(g, states, ckpt_path, report)}
    finally:
        report.close()
    return [trained[seed] for seed in settings.seeds]


def run_group(
    group: SeedGroup, states: dict[int, Any], ckpt_path: Path, report: RunReport
) -> list[TrainedSeed]:
    """Train until every seed of ``group`` has done its episodes; ``states`` (every seed's
    latest checkpoint entry) is updated and saved to ``ckpt_path`` on the way."""
    agents, replay, envs, update = group.agents, group.replay, group.envs, group.update_settings
    act = ArrayActor(agents, OBS_DIM)
    samplers = [s.sampling for s in agents.streams]
    obs = group.start_episodes()
    next_obs = obs.copy()
    reward = np.zeros((group.n_seeds, N_AGENTS), dtype=np.float32)
    terminated = np.zeros(group.n_seeds, dtype=bool)
    clock, timing = time.perf_counter, group.clock.timing
    kill_at_checkpoint = int(os.environ.get(KILL_AT_CHECKPOINT_ENV, "0"))
    checkpoints_written = 0
    for i in range(group.n_seeds):
        if group.progress[i].episodes_done == group.settings.episodes:
            group.finish(i, states)

    while group.running():
        # A finished seed is still acted for, stored (its stale arrays) and updated, the
        # batched actor and update having no per-seed switch, but its env is not
        # stepped and nothing of it is recorded: its result was taken when it finished.
        running = group.running()
        t0 = clock()
        sigma = float(agents.noise.sigma)
        warm_up = group.progress[running[0]].step_log.n < update.init_random_frames
        action = explore(agents, act, obs, warm_up)
        t1 = clock()
        for i in running:
            next_obs[i], reward[i], terminated[i] = envs[i].step_arrays(action[i])
        t2 = clock()
        replay.write(obs, action, reward, next_obs, terminated)
        t3 = clock()
        loss_q, loss_a = td3_updates(agents, replay, update, samplers)
        t4 = clock()
        if loss_q is not None:  # the thread count is chosen from the steps that update
            group.threads.step()
        timing["act_s"] += t1 - t0
        timing["env_s"] += t2 - t1
        timing["buffer_s"] += t3 - t2
        timing["update_s"] += t4 - t3
        obs[:] = next_obs
        checkpoint_due = False
        for i in running:
            if group.record_step(i, reward[i], sigma, action[i], loss_q, loss_a, terminated[i]):
                checkpoint_due |= end_episode(group, i, obs, states, report)
        if checkpoint_due:  # every seed at this agent step, some maybe mid-episode
            save_group_checkpoint(group, states, ckpt_path)
            checkpoints_written += 1
            if checkpoints_written == kill_at_checkpoint:
                os.kill(os.getpid(), signal.SIGKILL)
    return [group.finished[i] for i in range(group.n_seeds)]


def explore(agents: TD3Agents, act: ArrayActor, obs: np.ndarray, warm_up: bool) -> np.ndarray:
    """Every seed's action: uniform during the warm-up (sigma held), else the actor's with
    exploration noise, then one step of the noise's decay."""
    if warm_up:
        return uniform_actions(agents.streams, N_AGENTS, ACTION_DIM)
    action = act(obs)
    agents.noise.step()
    return action


def td3_updates(
    agents: TD3Agents, replay: SeedGroupReplay, update: UpdateSettings, samplers: Sequence[Any]
) -> tuple[list[float] | None, list[float] | None]:
    """``updates_per_step`` TD3 updates once the storage holds ``learning_starts``
    transitions; the last update's per-seed critic and actor losses (``None``: none)."""
    loss_q = loss_a = None
    if len(replay) >= update.learning_starts:
        for _ in range(update.updates_per_step):
            loss_q, loss_a = agents.update(replay.sample(update.batch_size, samplers))
    loss_q = None if loss_q is None else loss_q.tolist()
    loss_a = None if loss_a is None else loss_a.tolist()
    return loss_q, loss_a


def end_episode(
    group: SeedGroup, i: int, obs: np.ndarray, states: dict[int, Any], report: RunReport
) -> bool:
    """Record seed ``i``'s ended episode; finish the seed or reset its env (into
    ``obs[i]``). Whether a checkpoint is due."""
    p, env, settings = group.progress[i], group.envs[i], group.settings
    p.end_episode(env.unsafe)
    group.clock.record(i, p)
    sigma = float(group.agents.noise.sigma)
    group.log_episode(i, sigma)
    report.episode_done(p, sigma)
    if p.episodes_done == settings.episodes:
        group.finish(i, states)
        return True
    obs[i] = env.reset_arrays(p.episodes_done)
    return p.episodes_done % settings.checkpoint_every == 0


def save_group_checkpoint(group: SeedGroup, states: dict[int, Any], ckpt_path: Path) -> None:
    """Every running seed's entry at this agent step into ``states``, saved to ``ckpt_path``
    (with the finished seeds' and other runs' entries)."""
    for i in group.running():
        group.clock.record(i, group.progress[i])
        states[group.seeds[i]] = group.seed_state(i)
    save_checkpoint(ckpt_path, states)


def uniform_actions(streams: Sequence[Any], n_agents: int, action_dim: int) -> np.ndarray:
    """``(n_seeds, n_agents, action_dim)`` float32 actions uniform in [-1, 1], seed ``k``'s
    from its exploration generator (``streams[k].exploration``)."""
    return np.stack(
        [
            (2.0 * torch.rand((n_agents, action_dim), generator=s.exploration) - 1.0).numpy()
            for s in streams
        ]
    ).astype(np.float32)
