r"""TD3 training of the three gain-scheduling agents: the loop, checkpoints, the curve.

The loop reads top to bottom (CleanRL style). Per agent step ``k``:

1. act: :math:`a_k = \mathrm{clip}(\mu_\theta(s_k) + \sigma_k \epsilon, -1, 1)` with
   TorchRL's actor + :class:`~sts_repro.rl.agents.DecayingGaussianNoise`, then
   :math:`\sigma_{k+1} = \sigma_k (1 - d)`;
2. step the env 20 physics ticks; store :math:`(s_k, a_k, r_k, s_{k+1}, d_k)` in the
   replay buffer;
3. once the buffer holds ``learning_starts`` transitions, ``updates_per_step`` TD3
   updates on uniform mini-batches (:meth:`TD3Agents.update`: critics every update,
   actor and targets every ``policy_delay``-th).

**A lean loop, not a** ``Collector``. TorchRL's ``Collector`` yields batches of
``frames_per_batch`` frames; TD3 as in the paper updates after every agent step, so the
collector would run with ``frames_per_batch=1`` and pay its per-batch machinery (policy
call through its wrapper, ``step_mdp``, trajectory ids, a new TensorDict) 50,000 times.
The loop instead runs the actor network and the exploration module on a tensor that
shares memory with a numpy array, writes each transition into the replay storage from
one preallocated TensorDict viewing numpy arrays, and steps the env on arrays
(:meth:`SitToStandGainEnv.step_arrays`, the code path under its TorchRL ``_step``);
:func:`sts_repro.rl.env.bench_env` measures both env paths.

**Checkpoints** (``checkpoint.pt``, every ``checkpoint_every`` episodes and at the end)
hold the networks, targets, optimizers, noise std, replay buffer, the torch RNG state
and the logs; a rerun resumes after the last completed episode and continues exactly
as the uninterrupted run would have (the episodes are deterministic: keyframe start,
controller reset, warm-start cleared). A checkpoint written for another config or by
other code (see :func:`config_fingerprint`) is not resumed: the run starts afresh and
replaces it, as it replaces the policy.
"""

from __future__ import annotations

import hashlib
import json
import math
import statistics
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler

from sts_repro.artifacts import atomic_write, write_csv, write_json
from sts_repro.joints import JOINTS
from sts_repro.provenance import source_digest
from sts_repro.rl.agents import (
    ACTION_KEY,
    DONE_KEY,
    OBSERVATION_KEY,
    REWARD_KEY,
    TERMINATED_KEY,
    TD3Agents,
    build_td3,
)

CHECKPOINT_VERSION = 1
CURVE_COLUMNS = ("episode", "joint", "reward", "average_reward")


class TrainingError(ValueError):
    """A training config value or checkpoint is unusable (one line, names the key or file)."""


def make_replay_buffer(capacity: int, batch_size: int) -> TensorDictReplayBuffer:
    """Uniform replay buffer (Section 3.4: "sampled uniformly") on a preallocated storage.

    Sampling draws indices from torch's global generator, so ``torch.manual_seed``
    makes it reproducible.
    """
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(int(capacity)),
        sampler=RandomSampler(),
        batch_size=int(batch_size),
    )


def sample_batch(buffer: TensorDictReplayBuffer, batch_size: int) -> TensorDict:
    """A uniform mini-batch (with replacement) read straight from the buffer's storage.

    The same draw as the buffer's :class:`RandomSampler` (``torch.randint`` over the
    filled length), without ``sample()``'s sampler/writer/transform bookkeeping, which
    costs about as much as the indexing itself at 50,000 samples per run.
    """
    index = torch.randint(len(buffer), (batch_size,))
    return buffer.storage.get(index)


def random_transitions(n: int, n_agents: int, obs_dim: int, action_dim: int) -> TensorDict:
    """``n`` random transitions with the agent-group layout (for benchmarks and tests)."""
    return TensorDict(
        {
            OBSERVATION_KEY: torch.randn(n, n_agents, obs_dim),
            ACTION_KEY: torch.rand(n, n_agents, action_dim) * 2 - 1,
            ("next", *OBSERVATION_KEY): torch.randn(n, n_agents, obs_dim),
            ("next", *REWARD_KEY): -torch.rand(n, n_agents, 1),
            ("next", *DONE_KEY): torch.zeros(n, n_agents, 1, dtype=torch.bool),
            ("next", *TERMINATED_KEY): torch.zeros(n, n_agents, 1, dtype=torch.bool),
        },
        batch_size=[n],
    )


class PlainBatchedTD3:
    """The same TD3 update written as plain batched PyTorch: a benchmark reference only.

    Critics of all agents and both heads are one weight stack ``(2 n, in, out)``; every
    layer is one ``baddbmm``. Same schedule as :meth:`TD3Agents.update` (critics every
    call; actor and Polyak targets every ``policy_delay``-th call), same initialisation,
    fused Adam. Training uses TorchRL's ``TD3Loss``; this class only shows how much of
    an update is framework overhead.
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

    @staticmethod
    def _mlp(params: Sequence[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
        last = len(params) // 2 - 1
        for i in range(last + 1):
            x = torch.baddbmm(params[2 * i + 1], x, params[2 * i])
            if i < last:
                x = torch.relu_(x)
        return x

    def update(self, obs, action, reward, next_obs, terminated) -> None:
        """Shapes ``(n_agents, batch, dim)``; one critic (and maybe actor) step."""
        n, nc, batch = self.n, self.nc, obs.shape[1]
        with torch.no_grad():
            next_a = torch.tanh(self._mlp(self.target_actor, next_obs))
            eps = (torch.randn_like(next_a) * self.policy_noise).clamp(
                -self.noise_clip, self.noise_clip
            )
            next_a = (next_a + eps).clamp(-1.0, 1.0)
            q_next = self._mlp(
                self.target_critic, torch.cat([next_obs, next_a], -1).repeat(nc, 1, 1)
            )
            q_next = q_next.view(nc, n, batch, 1).amin(0)
            y = reward + self.gamma * (~terminated) * q_next
        q = self._mlp(self.critic, torch.cat([obs, action], -1).repeat(nc, 1, 1)).view(
            nc, n, batch, 1
        )
        loss_q = (q - y).pow(2).mean(dim=(1, 2, 3)).sum()
        self.critic_optim.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_optim.step()
        self.n_updates += 1
        if self.n_updates % self.policy_delay:
            return
        a = torch.tanh(self._mlp(self.actor, obs))
        q1 = [p.detach()[:n] for p in self.critic]
        loss_a = -self._mlp(q1, torch.cat([obs, a], -1)).mean()
        self.actor_optim.zero_grad(set_to_none=True)
        loss_a.backward()
        self.actor_optim.step()
        with torch.no_grad():
            for tgt, src in ((self.target_actor, self.actor), (self.target_critic, self.critic)):
                torch._foreach_lerp_(tgt, [p.detach() for p in src], self.tau)


def _median_block_ms(fn, n_updates: int, blocks: int) -> float:
    per_block = max(1, n_updates // blocks)
    times = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(per_block):
            fn()
        times.append((time.perf_counter() - t0) / per_block * 1e3)
    return statistics.median(times)


def bench_update(
    td3_cfg: Mapping[str, Any],
    *,
    n_agents: int = 3,
    obs_dim: int = 6,
    action_dim: int = 3,
    threads: Sequence[int] = (1, 2),
    n_updates: int = 600,
    warmup: int = 40,
    blocks: int = 6,
    variants: Mapping[str, Mapping[str, Any]] | None = None,
    buffer_transitions: int = 50_000,
    seed: int = 0,
) -> dict[str, Any]:
    """Per-update wall time of the TorchRL TD3 update beside plain batched PyTorch.

    Every figure includes sampling one mini-batch and averages the TD3 schedule
    (critic every update, actor and targets every ``policy_delay``-th). For each torch
    thread count the variants run in interleaved blocks in this process and the median
    block is reported, so load from other processes hits all variants alike.

    Returns
    -------
    dict
        ``{"batch_size", "hidden", "policy_delay", "results": [{"threads", "variant",
        "ms_per_update"}, ...], "sample_ms": {threads: ms}}``; variants are
        ``torchrl/<network>`` and ``plain``.
    """
    batch = int(td3_cfg["batch_size"])
    hidden = list(td3_cfg["actor_hidden"])
    old_threads = torch.get_num_threads()
    torch.manual_seed(seed)
    data = random_transitions(buffer_transitions, n_agents, obs_dim, action_dim)
    rb = make_replay_buffer(buffer_transitions, batch)
    rb.extend(data)
    flat = {k: data.get(k) for k in (OBSERVATION_KEY, ACTION_KEY)}
    flat["reward"] = data.get(("next", *REWARD_KEY))
    flat["next_obs"] = data.get(("next", *OBSERVATION_KEY))
    flat["terminated"] = data.get(("next", *TERMINATED_KEY))

    if variants is None:
        variants = {
            "torchrl/agent_group_mlp": {"network": "agent_group_mlp"},
            "torchrl/multiagent_mlp": {"network": "multiagent_mlp"},
        }
    runners = {}
    for name, overrides in variants.items():
        agents = build_td3({**td3_cfg, **overrides}, n_agents, obs_dim, action_dim)
        runners[name] = lambda agents=agents: agents.update(sample_batch(rb, batch))
    plain = PlainBatchedTD3(
        n_agents,
        obs_dim,
        action_dim,
        hidden,
        gamma=float(td3_cfg["gamma"]),
        tau=float(td3_cfg["tau"]),
        policy_noise=float(td3_cfg["target_policy_noise"]),
        noise_clip=float(td3_cfg["target_noise_clip"]),
        lr=float(td3_cfg["critic_lr"]),
        policy_delay=int(td3_cfg["policy_delay"]),
        num_critics=int(td3_cfg["num_critics"]),
    )

    def plain_step() -> None:
        idx = torch.randint(buffer_transitions, (batch,))
        obs, act = flat[OBSERVATION_KEY][idx], flat[ACTION_KEY][idx]
        rew, nxt, term = flat["reward"][idx], flat["next_obs"][idx], flat["terminated"][idx]
        plain.update(*(t.transpose(0, 1) for t in (obs, act, rew, nxt, term)))

    runners["plain"] = plain_step
    results, sample_ms = [], {}
    try:
        for n_threads in threads:
            torch.set_num_threads(int(n_threads))
            for fn in runners.values():
                for _ in range(warmup):
                    fn()
            acc: dict[str, list[float]] = {name: [] for name in runners}
            for _ in range(blocks):
                for name, fn in runners.items():
                    acc[name].append(_median_block_ms(fn, n_updates // blocks, 1))
            for name, vals in acc.items():
                results.append(
                    {
                        "threads": int(n_threads),
                        "variant": name,
                        "ms_per_update": statistics.median(vals),
                    }
                )
            sample_ms[int(n_threads)] = _median_block_ms(lambda: sample_batch(rb, batch), 200, 4)
    finally:
        torch.set_num_threads(old_threads)
    return {
        "batch_size": batch,
        "hidden": hidden,
        "n_agents": n_agents,
        "policy_delay": int(td3_cfg["policy_delay"]),
        "results": results,
        "sample_ms": sample_ms,
    }


# --- the training run -------------------------------------------------------------------


@dataclass(frozen=True)
class TrainSettings:
    """The ``train`` config node.

    Attributes
    ----------
    seed : seed of torch (network initialisation, exploration, sampling, target noise).
    episodes : training episodes (paper Table 7: 100).
    checkpoint_every : write ``checkpoint.pt`` every this many episodes.
    resume : continue from ``checkpoint.pt`` when it exists.
    average_window : episodes in the ``average_reward`` moving mean (MATLAB's
        ``ScoreAveragingWindowLength``, default 5).
    torch_threads : ``torch.set_num_threads`` for the run.
    out_dir : where ``policy.pt``, ``training_curve.csv``, ... go (``seed_<k>``).
    max_episode_steps : optional cap on agent steps per episode (``None``: the whole
        reference; 500 for 10 s).
    """

    seed: int
    episodes: int
    checkpoint_every: int
    resume: bool
    average_window: int
    torch_threads: int
    out_dir: Path
    max_episode_steps: int | None = None

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> TrainSettings:
        node = cfg["train"]
        try:
            settings = cls(
                seed=int(cfg["seed"]),
                episodes=int(node["episodes"]),
                checkpoint_every=int(node["checkpoint_every"]),
                resume=bool(node["resume"]),
                average_window=int(node["average_window"]),
                torch_threads=int(node["torch_threads"]),
                out_dir=Path(str(node["out_dir"])),
                max_episode_steps=None
                if node.get("max_episode_steps") is None
                else int(node["max_episode_steps"]),
            )
        except KeyError as err:
            raise TrainingError(f"train config: missing key {err.args[0]!r}") from None
        for name in ("episodes", "checkpoint_every", "average_window", "torch_threads"):
            if getattr(settings, name) < 1:
                raise TrainingError(f"train.{name}={getattr(settings, name)} must be >= 1")
        return settings


def config_fingerprint(cfg: Mapping[str, Any]) -> str:
    """Hash of what a checkpoint's training depends on: td3, env, controller, plant, seed,
    the reference file's content and the package's source (:func:`source_digest`).
    A checkpoint with another fingerprint is not resumed."""
    from omegaconf import OmegaConf

    parts = {}
    for key in ("td3", "env", "controller", "plant", "seed"):
        node = cfg[key]
        parts[key] = (
            OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
        )
    parts["train"] = {"max_episode_steps": cfg["train"].get("max_episode_steps")}
    parts["source"] = source_digest()
    digest = hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode())
    path = Path(str(cfg["train"]["reference_path"]))
    if path.exists():
        digest.update(path.read_bytes())
    return digest.hexdigest()


def moving_average(values: Sequence[float], window: int) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    x = np.asarray(values, dtype=float)
    c = np.concatenate([[0.0], np.cumsum(x)])
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def curve_frame(episode_rewards: np.ndarray, window: int):
    """``training_curve.csv`` rows: ``episode`` (1-based), ``joint``, ``reward`` (the
    episode's summed reward of that joint's agent), ``average_reward``."""
    import pandas as pd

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


class StepLog:
    """Per-agent-step series for the rerun recording (preallocated, saved in checkpoints)."""

    names = ("reward", "critic_loss", "actor_loss", "noise_std", "gain_scale")

    def __init__(self, capacity: int) -> None:
        self.n = 0
        self.reward = np.full((capacity, 3), np.nan, dtype=np.float32)
        self.critic_loss = np.full(capacity, np.nan, dtype=np.float32)
        self.actor_loss = np.full(capacity, np.nan, dtype=np.float32)
        self.noise_std = np.full(capacity, np.nan, dtype=np.float32)
        self.gain_scale = np.full((capacity, 3, 3), np.nan, dtype=np.float32)

    def state_dict(self) -> dict[str, Any]:
        return {
            "n": self.n,
            **{k: torch.from_numpy(getattr(self, k)[: self.n].copy()) for k in self.names},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.n = int(state["n"])
        for k in self.names:
            getattr(self, k)[: self.n] = state[k].numpy()

    def series(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k)[: self.n] for k in self.names}


class _TransitionSlot:
    """One transition as a TensorDict whose tensors share memory with numpy arrays.

    Writing the arrays and calling :meth:`write` copies one transition into the buffer's
    storage at the round-robin position ``n % capacity`` (``n`` transitions written so
    far) without building a TensorDict per step; ``buffer.add`` would also run the
    writer's bookkeeping and add an ``index`` entry, about twice the copy itself.
    """

    def __init__(self, n_agents: int, obs_dim: int, action_dim: int) -> None:
        self.obs = np.zeros((n_agents, obs_dim), dtype=np.float32)
        self.action = np.zeros((n_agents, action_dim), dtype=np.float32)
        self.next_obs = np.zeros((n_agents, obs_dim), dtype=np.float32)
        self.reward = np.zeros((n_agents, 1), dtype=np.float32)
        self.done = np.zeros((n_agents, 1), dtype=bool)
        t = torch.from_numpy
        self.td = TensorDict(
            {
                OBSERVATION_KEY: t(self.obs),
                ACTION_KEY: t(self.action),
                ("next", *OBSERVATION_KEY): t(self.next_obs),
                ("next", *REWARD_KEY): t(self.reward),
                ("next", *DONE_KEY): t(self.done),
                ("next", *TERMINATED_KEY): t(self.done),
            },
            batch_size=[],
        )

    def write(self, buffer: TensorDictReplayBuffer, n_written: int) -> None:
        storage = buffer.storage
        storage.set(n_written % storage.max_size, self.td)


class _Actor:
    """Exploration policy on arrays: TorchRL's actor network and the exploration module
    applied to a tensor sharing memory with a numpy array. Same maths as
    ``agents.policy`` (``TensorDictSequential(actor, noise)``) without building and
    routing a TensorDict per agent step (about 4x the network's cost at batch size 1)."""

    def __init__(self, agents: TD3Agents, n_agents: int, obs_dim: int) -> None:
        self.net = agents.actor.module  # nn.Sequential(agent-group MLP, Tanh)
        self.noise = agents.noise
        self.obs = np.zeros((n_agents, obs_dim), dtype=np.float32)
        self._obs_t = torch.from_numpy(self.obs)

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        np.copyto(self.obs, obs)
        return self.noise.add_noise(self.net(self._obs_t)).numpy()


def save_checkpoint(path: Path, state: Mapping[str, Any]) -> None:
    """Atomic ``torch.save`` (a kill during the write leaves the previous checkpoint)."""
    atomic_write(path, lambda fh: torch.save(dict(state), fh))


def load_checkpoint(path: Path, fingerprint: str) -> dict[str, Any] | None:
    """Load ``checkpoint.pt`` (``weights_only=True``); ``None`` when it was written for
    another config or code (another ``fingerprint``)."""
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as err:  # a truncated or foreign file
        raise TrainingError(
            f"{path}: not a readable training checkpoint ({type(err).__name__})"
        ) from None
    if not isinstance(state, dict) or state.get("version") != CHECKPOINT_VERSION:
        raise TrainingError(f"{path}: not a version-{CHECKPOINT_VERSION} training checkpoint")
    if state.get("fingerprint") != fingerprint:
        return None
    return state


def save_policy(
    out_dir: Path, agents: TD3Agents, cfg: Mapping[str, Any], env_settings: Mapping[str, Any]
) -> Path:
    """``policy.pt``: the actor's state dict (plain tensors, ``weights_only``-loadable),
    and ``policy.json``: what :func:`sts_repro.rl.policy.load_policy` needs to rebuild
    the actor and the observation (network kind and sizes, obs scales, agent step)."""
    from omegaconf import OmegaConf

    td3 = cfg["td3"]
    state = {k: v.detach().clone() for k, v in agents.actor.state_dict().items()}
    path = atomic_write(out_dir / "policy.pt", lambda fh: torch.save(state, fh))
    meta = {
        "format": "sts_repro.td3_gain_scheduler/1",
        "joints": list(JOINTS),
        "network": str(td3["network"]),
        "actor_hidden": [int(h) for h in td3["actor_hidden"]],
        "activation": str(td3["activation"]),
        "env": env_settings,
        "controller": OmegaConf.to_container(cfg["controller"], resolve=True)
        if OmegaConf.is_config(cfg["controller"])
        else dict(cfg["controller"]),
        "seed": int(cfg["seed"]),
    }
    write_json(out_dir / "policy.json", meta)
    return path


def run(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Train the three TD3 agents of one seed; write the seed's artifacts.

    Writes under ``train.out_dir``: ``policy.pt`` (actor state dict), ``policy.json``,
    ``training_curve.csv``, ``fig14_training.{png,pdf}``, ``checkpoint.pt``,
    ``training_summary.json``, and (``logging.enabled``) ``<rerun_dir>/train_seed_<k>.rrd``.

    Returns
    -------
    dict with ``curve`` (DataFrame), ``episodes``, ``agent_steps``, ``wall_time_s``,
    ``timing`` (seconds in env, acting, buffer, updates) and ``out_dir``.
    """
    settings = TrainSettings.from_config(cfg)
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(settings.torch_threads)
    try:
        return _train(cfg, settings)
    finally:
        torch.set_num_threads(previous_threads)


def _train(cfg: Mapping[str, Any], settings: TrainSettings) -> dict[str, Any]:
    from sts_repro.rl.env import ACTION_DIM, N_AGENTS, OBS_DIM, make_gain_env

    td3_cfg = cfg["td3"]
    out_dir = settings.out_dir
    torch.manual_seed(settings.seed)
    fingerprint = config_fingerprint(cfg)

    env = make_gain_env(cfg)
    agents = build_td3(td3_cfg, N_AGENTS, OBS_DIM, ACTION_DIM)
    batch_size = int(td3_cfg["batch_size"])
    learning_starts = max(int(td3_cfg["learning_starts"]), batch_size)
    updates_per_step = int(td3_cfg["updates_per_step"])
    if updates_per_step < 0:
        raise TrainingError(f"td3.updates_per_step={updates_per_step} must be >= 0")
    buffer = make_replay_buffer(int(td3_cfg["buffer_size"]), batch_size)
    # Only once the config has been validated: a refused run leaves no empty seed folder.
    out_dir.mkdir(parents=True, exist_ok=True)
    max_steps = (
        env.max_steps
        if settings.max_episode_steps is None
        else min(env.max_steps, settings.max_episode_steps)
    )
    step_log = StepLog(settings.episodes * max_steps)
    episode_rewards = np.zeros((settings.episodes, N_AGENTS))
    episode_end_step = np.zeros(settings.episodes, dtype=np.int64)
    episode_unsafe = np.zeros(settings.episodes, dtype=bool)
    timing = {"env_s": 0.0, "act_s": 0.0, "buffer_s": 0.0, "update_s": 0.0}
    n_updates = 0
    start_episode, elapsed_before = 0, 0.0

    ckpt_path = out_dir / "checkpoint.pt"
    state = None
    if settings.resume and ckpt_path.exists():
        state = load_checkpoint(ckpt_path, fingerprint)
        if state is None:
            print(
                f"[train seed {settings.seed}] {ckpt_path} was written for another config or "
                "code (td3/env/controller/plant/seed/reference/source): starting afresh",
                flush=True,
            )
    if state is not None:
        start_episode = int(state["episode"])
        if start_episode > settings.episodes:
            raise TrainingError(
                f"{ckpt_path}: has {start_episode} episodes, more than "
                f"train.episodes={settings.episodes}"
            )
        agents.load_state_dict(state["agents"])
        buffer.load_state_dict(state["buffer"])
        step_log.load_state_dict(state["step_log"])
        episode_rewards[:start_episode] = state["episode_rewards"].numpy()
        episode_end_step[:start_episode] = state["episode_end_step"].numpy()
        episode_unsafe[:start_episode] = state["episode_unsafe"].numpy()
        timing.update(state["timing"])
        n_updates = int(state["n_updates"])
        elapsed_before = float(state["elapsed_s"])
        torch.set_rng_state(state["torch_rng"])
        print(
            f"[train seed {settings.seed}] resumed from {ckpt_path} after episode {start_episode}",
            flush=True,
        )

    def checkpoint(done_episodes: int, elapsed: float) -> None:
        save_checkpoint(
            ckpt_path,
            {
                "version": CHECKPOINT_VERSION,
                "fingerprint": fingerprint,
                "episode": done_episodes,
                "agents": agents.state_dict(),
                "buffer": buffer.state_dict(),
                "step_log": step_log.state_dict(),
                "episode_rewards": torch.from_numpy(episode_rewards[:done_episodes].copy()),
                "episode_end_step": torch.from_numpy(episode_end_step[:done_episodes].copy()),
                "episode_unsafe": torch.from_numpy(episode_unsafe[:done_episodes].copy()),
                "timing": dict(timing),
                "n_updates": n_updates,
                "elapsed_s": elapsed,
                "torch_rng": torch.get_rng_state(),
            },
        )

    act = _Actor(agents, N_AGENTS, OBS_DIM)
    slot = _TransitionSlot(N_AGENTS, OBS_DIM, ACTION_DIM)
    noise = agents.noise
    clock = time.perf_counter
    started = clock()
    for episode in range(start_episode, settings.episodes):
        t0 = clock()
        obs = env.reset_arrays()
        timing["env_s"] += clock() - t0
        ret = np.zeros(N_AGENTS)
        for _ in range(max_steps):
            t0 = clock()
            action = act(obs)
            sigma = float(noise.sigma)
            noise.step()
            t1 = clock()
            next_obs, reward, terminated = env.step_arrays(action)
            t2 = clock()
            np.copyto(slot.obs, obs)
            np.copyto(slot.action, action)
            np.copyto(slot.next_obs, next_obs)
            slot.reward[:, 0] = reward
            slot.done[:] = terminated
            slot.write(buffer, step_log.n)  # one transition per agent step so far
            t3 = clock()
            k = step_log.n
            step_log.reward[k] = reward
            step_log.noise_std[k] = sigma
            step_log.gain_scale[k] = 1.0 + 0.5 * action
            if len(buffer) >= learning_starts:
                for _ in range(updates_per_step):
                    loss_q, loss_a = agents.update(sample_batch(buffer, batch_size))
                    n_updates += 1
                step_log.critic_loss[k] = float(loss_q)
                if loss_a is not None:
                    step_log.actor_loss[k] = float(loss_a)
            step_log.n = k + 1
            t4 = clock()
            timing["act_s"] += t1 - t0
            timing["env_s"] += t2 - t1
            timing["buffer_s"] += t3 - t2
            timing["update_s"] += t4 - t3
            ret += reward
            obs = next_obs
            if terminated:
                break
        episode_rewards[episode] = ret
        episode_end_step[episode] = step_log.n - 1
        episode_unsafe[episode] = env.unsafe
        elapsed = elapsed_before + clock() - started
        rewards = "  ".join(f"{j} {ret[i]:9.2f}" for i, j in enumerate(JOINTS))
        flag = "  UNSAFE" if env.unsafe else ""
        print(
            f"[train seed {settings.seed}] episode {episode + 1:3d}/{settings.episodes}  "
            f"reward {rewards}"
            f"  sigma {float(noise.sigma):.3f}  steps {step_log.n}  elapsed {elapsed:7.1f} s{flag}",
            flush=True,
        )
        done_episodes = episode + 1
        if done_episodes % settings.checkpoint_every == 0 or done_episodes == settings.episodes:
            checkpoint(done_episodes, elapsed)

    elapsed = elapsed_before + clock() - started
    curve = curve_frame(episode_rewards, settings.average_window)
    write_csv(out_dir / "training_curve.csv", curve)
    policy_path = save_policy(out_dir, agents, cfg, env.settings.to_dict())
    outputs = {"policy": policy_path, "curve": out_dir / "training_curve.csv"}
    from sts_repro.report.figures import training_figure

    outputs["figure"] = training_figure({settings.seed: curve}, out_dir / "fig14_training")
    steps = int(step_log.n)
    summary = {
        "seed": settings.seed,
        "episodes": settings.episodes,
        "agent_steps": steps,
        "updates": n_updates,
        "unsafe_episodes": int(episode_unsafe.sum()),
        "wall_time_s": elapsed,
        "timing_s": timing,
        "env_frames_per_s": steps / timing["env_s"] if timing["env_s"] > 0 else None,
        "ms_per_update": 1e3 * timing["update_s"] / n_updates if n_updates else None,
        "torch_threads": settings.torch_threads,
        "final_noise_std": float(noise.sigma),
    }
    write_json(out_dir / "training_summary.json", summary)
    logging_cfg = cfg.get("logging") if hasattr(cfg, "get") else None
    if logging_cfg is not None and bool(logging_cfg.get("enabled", False)):
        outputs["recording"] = _write_recording(
            cfg, settings, step_log, episode_rewards, episode_end_step
        )
    print(
        f"[train seed {settings.seed}] {steps} agent steps, {n_updates} updates in {elapsed:.1f} s "
        f"(env {timing['env_s']:.1f} s, updates {timing['update_s']:.1f} s, "
        f"acting {timing['act_s']:.1f} s)",
        flush=True,
    )
    return {
        "curve": curve,
        "episodes": settings.episodes,
        "agent_steps": steps,
        "updates": n_updates,
        "wall_time_s": elapsed,
        "timing": timing,
        "summary": summary,
        "out_dir": out_dir,
        "outputs": outputs,
    }


def _write_recording(
    cfg, settings: TrainSettings, step_log: StepLog, episode_rewards, episode_end_step
) -> Path:
    from sts_repro.logging.recording import (
        log_training_episodes,
        log_training_steps,
        recording,
        training_blueprint,
    )

    path = Path(str(cfg["paths"]["rerun_dir"])) / f"train_seed_{settings.seed}.rrd"
    with recording(path, blueprint=training_blueprint()) as rec:
        log_training_steps(rec, np.arange(step_log.n), step_log.series())
        log_training_episodes(
            rec,
            np.arange(1, settings.episodes + 1),
            {"return": episode_rewards},
            agent_step=episode_end_step,
        )
    return path
