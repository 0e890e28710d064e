"""TD3 training throughput: environment frames per second on both env paths, and the
TorchRL ``TD3Loss`` update of a seed group beside separate single-seed updates and the
same update in plain batched PyTorch."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch

from sts_repro.bench.co_load import main_thread_count
from sts_repro.bench.settings import BenchSettings
from sts_repro.rl.agents import build_td3
from sts_repro.rl.env import ACTION_DIM, N_AGENTS, SitToStandGainEnv, make_gain_env
from sts_repro.rl.networks import (
    ACTION_KEY,
    NETWORK_KINDS,
    OBSERVATION_KEY,
    REWARD_KEY,
    TERMINATED_KEY,
    agent_mlp_forward,
)
from sts_repro.rl.replay import SeedGroupReplay, random_transitions

SEED_GROUP_OVERHEAD_TARGET = 1.3
"""Target of the update of five seeds in one group: time per seed-update at most this many
times plain batched PyTorch's."""

PAPER_EPISODES = 100
"""Training episodes per seed of the paper's budget (Table 7), for which the training
targets below are set."""

TRAINING_MINUTES_TARGET = {5: 16.0, 3: 11.0}
"""Targets of a group's training loop on the paper's budget on this 2-core machine:
minutes, by the number of seeds trained together."""

TRAINING_CPU_TARGET = 1.9
"""Target of the training loop's CPU utilisation (process CPU time over wall time)."""


def _layer_pairs(params: Sequence[torch.Tensor]) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """``[W0, b0, W1, b1, ...]`` -> ``[(W0, b0), (W1, b1), ...]``."""
    return list(zip(params[0::2], params[1::2], strict=True))


class PlainBatchedTD3:
    """The same TD3 update written as plain batched PyTorch: a benchmark reference only.

    Critics of all agents and both heads are one weight stack ``(2 n, in, out)``; every
    layer is one ``baddbmm`` (:func:`~sts_repro.rl.networks.agent_mlp_forward`, the
    training network's forward). Same schedule as :meth:`TD3Agents.update` (critics every
    call; actor and Polyak targets every ``policy_delay``-th call), same initialisation,
    fused Adam. Training uses TorchRL's ``TD3Loss``; this class only shows how much of an
    update is framework overhead.
    """

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        action_dim: int,
        hidden: Sequence[int],
        *,
        gamma: float = 0.995,
        tau: float = 0.005,
        policy_noise: float = 0.2,
        noise_clip: float = 0.5,
        lr: float = 1e-3,
        policy_delay: int = 2,
        num_critics: int = 2,
    ) -> None:
        self.n, self.nc = n_agents, num_critics
        self.gamma, self.tau = gamma, tau
        self.policy_noise, self.noise_clip = policy_noise, noise_clip
        self.policy_delay, self.n_updates = policy_delay, 0
        # Flat [W0, b0, W1, b1, ...] lists: what the optimizers and the foreach lerp take.
        self.actor = self._init(n_agents, [obs_dim, *hidden, action_dim])
        self.critic = self._init(num_critics * n_agents, [obs_dim + action_dim, *hidden, 1])
        self.target_actor = [p.detach().clone() for p in self.actor]
        self.target_critic = [p.detach().clone() for p in self.critic]
        self.actor_optim = torch.optim.Adam(self.actor, lr=lr, fused=True)
        self.critic_optim = torch.optim.Adam(self.critic, lr=lr, fused=True)

    @staticmethod
    def _init(groups: int, sizes: Sequence[int]) -> list[torch.Tensor]:
        params = []
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = math.sqrt(6.0 / (fan_in + fan_out))
            params.append(
                torch.empty(groups, fan_in, fan_out).uniform_(-bound, bound).requires_grad_()
            )
            params.append(torch.zeros(groups, 1, fan_out, requires_grad=True))
        return params

    def update(self, obs, action, reward, next_obs, terminated) -> None:
        """Shapes ``(n_agents, batch, dim)``; one critic (and maybe actor) step."""
        n, nc, batch = self.n, self.nc, obs.shape[1]
        with torch.no_grad():
            next_a = torch.tanh(agent_mlp_forward(_layer_pairs(self.target_actor), next_obs))
            eps = (torch.randn_like(next_a) * self.policy_noise).clamp(
                -self.noise_clip, self.noise_clip
            )
            next_a = (next_a + eps).clamp(-1.0, 1.0)
            q_next = agent_mlp_forward(
                _layer_pairs(self.target_critic),
                torch.cat([next_obs, next_a], -1).repeat(nc, 1, 1),
            )
            q_next = q_next.view(nc, n, batch, 1).amin(0)
            y = reward + self.gamma * (~terminated) * q_next
        q = agent_mlp_forward(
            _layer_pairs(self.critic), torch.cat([obs, action], -1).repeat(nc, 1, 1)
        ).view(nc, n, batch, 1)
        loss_q = (q - y).pow(2).mean(dim=(1, 2, 3)).sum()
        self.critic_optim.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_optim.step()
        self.n_updates += 1
        if self.n_updates % self.policy_delay:
            return
        a = torch.tanh(agent_mlp_forward(_layer_pairs(self.actor), obs))
        q1 = _layer_pairs([p.detach()[:n] for p in self.critic])
        loss_a = -agent_mlp_forward(q1, torch.cat([obs, a], -1)).mean()
        self.actor_optim.zero_grad(set_to_none=True)
        loss_a.backward()
        self.actor_optim.step()
        with torch.no_grad():
            for tgt, src in ((self.target_actor, self.actor), (self.target_critic, self.critic)):
                torch._foreach_lerp_(tgt, [p.detach() for p in src], self.tau)


def _median_block_ms(fn: Callable[[], Any], n_updates: int, blocks: int) -> float:
    per_block = max(1, n_updates // blocks)
    times = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(per_block):
            fn()
        times.append((time.perf_counter() - t0) / per_block * 1e3)
    return statistics.median(times)


def _group_update(
    td3_cfg: Mapping[str, Any],
    n_seeds: int,
    transitions: int,
    obs_dim: int,
    action_dim: int,
) -> Callable[[], Any]:
    # The training loop's update of n_seeds seeds: its mini-batch draw and TD3Loss update.
    agents = build_td3(td3_cfg, range(n_seeds), N_AGENTS, obs_dim, action_dim)
    replay = SeedGroupReplay(transitions, n_seeds, N_AGENTS, obs_dim, action_dim)
    replay.extend([random_transitions(transitions, N_AGENTS, obs_dim, action_dim)] * n_seeds)
    samplers = [s.sampling for s in agents.streams]
    batch = int(td3_cfg["batch_size"])
    return lambda: agents.update(replay.sample(batch, samplers))


def _plain_update(
    td3_cfg: Mapping[str, Any], n_agents: int, transitions: int, obs_dim: int, action_dim: int
) -> Callable[[], None]:
    plain = PlainBatchedTD3(
        n_agents,
        obs_dim,
        action_dim,
        list(td3_cfg["actor_hidden"]),
        gamma=float(td3_cfg["gamma"]),
        tau=float(td3_cfg["tau"]),
        policy_noise=float(td3_cfg["target_policy_noise"]),
        noise_clip=float(td3_cfg["target_noise_clip"]),
        lr=float(td3_cfg["critic_lr"]),
        policy_delay=int(td3_cfg["policy_delay"]),
        num_critics=int(td3_cfg["num_critics"]),
    )
    data = random_transitions(transitions, n_agents, obs_dim, action_dim)
    flat = [
        data.get(k)
        for k in (
            OBSERVATION_KEY,
            ACTION_KEY,
            ("next", *REWARD_KEY),
            ("next", *OBSERVATION_KEY),
            ("next", *TERMINATED_KEY),
        )
    ]
    batch = int(td3_cfg["batch_size"])

    def step() -> None:
        idx = torch.randint(transitions, (batch,))
        plain.update(*(t[idx].transpose(0, 1) for t in flat))

    return step


def bench_update(
    td3_cfg: Mapping[str, Any],
    *,
    seed_counts: Sequence[int] = (1, 3, 5),
    threads: Sequence[int] = (1, 2),
    n_updates: int = 600,
    warmup: int = 40,
    blocks: int = 6,
    obs_dim: int = 6,
    action_dim: int = 3,
    buffer_transitions: int = 50_000,
    seed: int = 0,
) -> dict[str, Any]:
    """Per-update wall time of the TorchRL update of ``K`` seeds in one agent group, beside
    ``K`` separate single-seed updates and the same update in plain batched PyTorch.

    For each ``K`` of ``seed_counts``: ``torchrl/<network>`` the training loop's update of
    a ``K``-seed group (``K x 3`` agents; each seed's mini-batch drawn from its own
    column of a :class:`~sts_repro.rl.replay.SeedGroupReplay`), ``plain``
    :class:`PlainBatchedTD3` of ``K x 3`` agents. At one seed also the other network kind
    (``torchrl/multiagent_mlp``: TorchRL's ``MultiAgentMLP``, the same maths). Every
    figure includes drawing one mini-batch and averages the TD3 schedule (critic every
    update, actor and targets every ``policy_delay``-th). For each torch thread count the
    variants run in interleaved blocks in this process and the median block is reported,
    so load from other processes hits all variants alike.

    Returns
    -------
    dict
        ``{"batch_size", "hidden", "agents_per_seed", "policy_delay", "results":
        [{"threads", "seeds", "variant", "ms_per_update"}, ...], "seed_groups":
        [{"threads", "seeds", "ms_per_update", "ms_per_seed_update",
        "separate_processes_ms", "plain_ms", "plain_ms_per_seed", "overhead_over_plain"},
        ...]}``. ``separate_processes_ms`` is ``K`` times the one-seed update (what ``K``
        processes of one seed each would spend on one core); ``overhead_over_plain`` the
        group's time per seed-update over plain PyTorch's.
    """
    batch = int(td3_cfg["batch_size"])
    network = str(td3_cfg["network"])
    other_network = next(k for k in NETWORK_KINDS if k != network)
    old_threads = torch.get_num_threads()
    torch.manual_seed(seed)  # the random transitions and plain PyTorch's draws
    seed_counts = sorted({int(k) for k in seed_counts} | {1})
    runners: dict[tuple[int, str], Callable[[], Any]] = {}
    for k in seed_counts:
        runners[k, f"torchrl/{network}"] = _group_update(
            td3_cfg, k, buffer_transitions, obs_dim, action_dim
        )
        runners[k, "plain"] = _plain_update(
            td3_cfg, k * N_AGENTS, buffer_transitions, obs_dim, action_dim
        )
    runners[1, f"torchrl/{other_network}"] = _group_update(
        {**td3_cfg, "network": other_network}, 1, buffer_transitions, obs_dim, action_dim
    )
    results, groups = [], []
    try:
        for n_threads in threads:
            torch.set_num_threads(int(n_threads))
            ms = _interleaved_median_ms(runners, warmup, blocks, n_updates)
            for (k, variant), value in ms.items():
                results.append(
                    {
                        "threads": int(n_threads),
                        "seeds": k,
                        "variant": variant,
                        "ms_per_update": value,
                    }
                )
            groups += _seed_group_rows(ms, seed_counts, network, int(n_threads))
    finally:
        torch.set_num_threads(old_threads)
    return {
        "batch_size": batch,
        "hidden": list(td3_cfg["actor_hidden"]),
        "agents_per_seed": N_AGENTS,
        "policy_delay": int(td3_cfg["policy_delay"]),
        "results": results,
        "seed_groups": groups,
    }


def _interleaved_median_ms(
    runners: Mapping[tuple[int, str], Callable[[], Any]], warmup: int, blocks: int, n_updates: int
) -> dict[tuple[int, str], float]:
    """Each runner's median block time (ms per call) after ``warmup`` calls each, the
    runners taking turns block by block (``n_updates // blocks`` calls a block)."""
    for fn in runners.values():
        for _ in range(warmup):
            fn()
    acc: dict[tuple[int, str], list[float]] = {key: [] for key in runners}
    for _ in range(blocks):
        for key, fn in runners.items():
            acc[key].append(_median_block_ms(fn, n_updates // blocks, 1))
    return {key: statistics.median(vals) for key, vals in acc.items()}


def _seed_group_rows(
    ms: Mapping[tuple[int, str], float], seed_counts: Sequence[int], network: str, n_threads: int
) -> list[dict[str, Any]]:
    """Per ``K`` of ``seed_counts``: the ``K``-seed group's update against ``K`` separate
    one-seed updates and plain batched PyTorch of the same size."""
    single = ms[1, f"torchrl/{network}"]
    rows = []
    for k in seed_counts:
        group, plain = ms[k, f"torchrl/{network}"], ms[k, "plain"]
        rows.append(
            {
                "threads": n_threads,
                "seeds": k,
                "ms_per_update": group,
                "ms_per_seed_update": group / k,
                "separate_processes_ms": k * single,
                "plain_ms": plain,
                "plain_ms_per_seed": plain / k,
                "overhead_over_plain": group / plain,
            }
        )
    return rows


def training_targets(
    runs: Sequence[Mapping[str, Any]], update: Mapping[str, Any] | None
) -> list[dict[str, Any]]:
    """The last ``make train``'s groups against the training targets.

    One row per group (its seeds' ``training_summary.json`` hold the group's times, each
    up to when that seed finished; the group's last seed is taken):
    ``minutes`` of training loop and ``cpu_utilisation`` against
    :data:`TRAINING_MINUTES_TARGET` and :data:`TRAINING_CPU_TARGET` (``None``: no target,
    for another number of seeds or not the paper's :data:`PAPER_EPISODES`), and
    ``floor_minutes``: the run's number of updates of :class:`PlainBatchedTD3` of the
    group's size at this benchmark's speed (``update``, :func:`bench_update`'s result, at
    the thread count most of its steps ran at, :func:`main_thread_count`) plus the run's
    env stepping: the same maths with no framework
    around it (``None`` when the benchmark did not time that size). The machine's speed
    drifts between hours, so the floor is a reading of the benchmark's hour, not of the
    run's.
    """
    plain = {
        (int(g["threads"]), int(g["seeds"])): float(g["plain_ms"])
        for g in (update or {}).get("seed_groups", [])
    }
    # A group's seeds finish within an agent step of each other; its last one is its time.
    last: dict[tuple[int, ...], Mapping[str, Any]] = {}
    for run in runs:
        group = tuple(run.get("group") or ())
        if group and isinstance(run.get("wall_time_s"), int | float):
            if group not in last or run["wall_time_s"] > last[group]["wall_time_s"]:
                last[group] = run
    rows = []
    for group, run in last.items():
        k, minutes = len(group), float(run["wall_time_s"]) / 60.0
        paper_budget = run.get("episodes") == PAPER_EPISODES
        target = TRAINING_MINUTES_TARGET.get(k) if paper_budget else None
        cpu = run.get("cpu_utilisation")
        plain_ms = plain.get((main_thread_count(run), k))
        env_s = (run.get("timing_s") or {}).get("env_s")
        floor = None
        if plain_ms is not None and env_s is not None and run.get("updates") is not None:
            floor = (int(run["updates"]) * plain_ms / 1e3 + float(env_s)) / 60.0
        rows.append(
            {
                "group": list(group),
                "seeds": k,
                "episodes": run.get("episodes"),
                "minutes": minutes,
                "minutes_target": target,
                "meets_minutes_target": None if target is None else minutes <= target,
                "cpu_utilisation": cpu,
                "cpu_target": TRAINING_CPU_TARGET if paper_budget else None,
                "meets_cpu_target": None
                if cpu is None or not paper_budget
                else float(cpu) >= TRAINING_CPU_TARGET,
                "floor_minutes": floor,
            }
        )
    return rows


def bench_env(env: SitToStandGainEnv, episodes: int = 1, seed: int = 0) -> dict[str, float]:
    """Agent frames per second of one env on both paths, with random actions.

    ``arrays``: :meth:`~SitToStandGainEnv.reset_arrays` /
    :meth:`~SitToStandGainEnv.step_arrays` (the training loop's path); ``torchrl``:
    ``env.rollout`` (TensorDicts, ``EnvBase.step`` checks, ``step_mdp``). Physics ticks
    per second follow as ``frames_per_s * ticks_per_step``.
    """
    rng = np.random.default_rng(seed)
    frames, t0 = 0, time.perf_counter()
    for _ in range(episodes):
        env.reset_arrays()
        terminated = False
        while not terminated:
            _, _, terminated = env.step_arrays(rng.uniform(-1, 1, (N_AGENTS, ACTION_DIM)))
            frames += 1
    arrays = frames / (time.perf_counter() - t0)
    frames, t0 = 0, time.perf_counter()
    for _ in range(episodes):
        frames += env.rollout(env.max_steps + 1, break_when_any_done=True).shape[0]
    torchrl_fps = frames / (time.perf_counter() - t0)
    return {
        "arrays_frames_per_s": arrays,
        "torchrl_frames_per_s": torchrl_fps,
        "ticks_per_step": float(env.ticks_per_step),
    }


def td3_benchmark(train_cfg: Mapping, settings: BenchSettings) -> dict[str, Any]:
    """Environment frames per second (both env paths) and gradient updates per second
    (TorchRL ``TD3Loss`` variants beside plain batched PyTorch); ``bench.json``'s ``td3``."""
    env = bench_env(make_gain_env(train_cfg), episodes=settings.env_episodes)
    update = bench_update(
        train_cfg["td3"],
        seed_counts=settings.td3_seeds,
        threads=settings.td3_threads,
        n_updates=settings.td3_updates,
    )
    for row in update["results"]:
        row["updates_per_s"] = 1e3 / row["ms_per_update"]
    return {"env": env, "update": update}
