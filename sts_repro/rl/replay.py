"""The training loop's array fast path: the seeds' replay storage, and the exploration
policy on numpy arrays.

TD3 as in the paper updates after every agent step, 50,000 times a run; at batch size 1
TorchRL's per-step machinery (building and routing a TensorDict, ``buffer.add``'s writer
bookkeeping, ``sample()``'s sampler and transforms) costs several times the maths. The
pieces here do the same maths on tensors that share memory with preallocated numpy
arrays: :class:`ArrayActor` acts, :class:`SeedGroupReplay` stores and draws.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage

from sts_repro.rl.agent_group import TD3Agents
from sts_repro.rl.networks import (
    ACTION_KEY,
    DONE_KEY,
    OBSERVATION_KEY,
    REWARD_KEY,
    TERMINATED_KEY,
)

TRANSITION_KEYS = (
    OBSERVATION_KEY,
    ACTION_KEY,
    ("next", *OBSERVATION_KEY),
    ("next", *REWARD_KEY),
    ("next", *DONE_KEY),
    ("next", *TERMINATED_KEY),
)
"""The entries of a stored transition :math:`(s, a, s', r, d)` (``done`` = ``terminated``)."""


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


def _flat_key(key: tuple[str, ...]) -> str:
    return ".".join(key)


class SeedGroupReplay:
    """The replay storage of a seed group: one TorchRL ``LazyTensorStorage`` whose row
    ``n`` holds every seed's ``n``-th transition, ``(n_seeds, agents_per_seed, ...)``.

    Seed ``k`` owns column ``k``: its transitions are written there and its mini-batches
    are drawn from there only, with indices from its own generator (uniform with
    replacement over the filled rows, Section 3.4: "sampled uniformly"), so they are the
    indices and transitions it would draw alone. One storage rather than one per seed
    because the seeds step in lockstep (every row is filled for all of them at once) and
    a mini-batch of all seeds is then one ``index_select`` per entry, about a third of the
    cost of ``K`` separate draws and a concatenation.

    Writing goes through a transition slot whose tensors share memory with numpy arrays:
    :meth:`write` copies the seeds' arrays in and the slot into the storage at the
    round-robin position ``n_written % capacity``, with no TensorDict per step;
    ``buffer.add`` would also run the writer's bookkeeping and add an ``index`` entry,
    about twice the copy itself.
    """

    def __init__(
        self, capacity: int, n_seeds: int, agents_per_seed: int, obs_dim: int, action_dim: int
    ) -> None:
        self.storage = LazyTensorStorage(int(capacity))
        self.n_seeds, self.agents_per_seed = int(n_seeds), int(agents_per_seed)
        self.n_written = 0
        shape = (self.n_seeds, self.agents_per_seed)
        self.obs = np.zeros((*shape, obs_dim), dtype=np.float32)
        self.action = np.zeros((*shape, action_dim), dtype=np.float32)
        self.next_obs = np.zeros((*shape, obs_dim), dtype=np.float32)
        self.reward = np.zeros((*shape, 1), dtype=np.float32)
        self.done = np.zeros((*shape, 1), dtype=bool)
        t = torch.from_numpy
        self.slot = TensorDict(
            dict(
                zip(
                    TRANSITION_KEYS,
                    (
                        t(self.obs),
                        t(self.action),
                        t(self.next_obs),
                        t(self.reward),
                        t(self.done),
                        t(self.done),
                    ),
                    strict=True,
                )
            ),
            batch_size=[self.n_seeds],
        )
        self._seed_column = torch.arange(self.n_seeds)

    def __len__(self) -> int:
        return len(self.storage)

    def write(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
    ) -> None:
        """Store every seed's :math:`(s, a, r, s', d)`: ``obs``, ``next_obs``
        ``(n_seeds, agents_per_seed, obs_dim)``, ``action`` ``(n_seeds, agents_per_seed,
        action_dim)``, ``reward`` ``(n_seeds, agents_per_seed)``, ``terminated``
        ``(n_seeds,)``."""
        np.copyto(self.obs, obs)
        np.copyto(self.action, action)
        np.copyto(self.next_obs, next_obs)
        self.reward[..., 0] = reward
        self.done[:] = np.asarray(terminated).reshape(-1, 1, 1)
        self.storage.set(self.n_written % self.storage.max_size, self.slot)
        self.n_written += 1

    def sample(self, batch_size: int, generators: Sequence[torch.Generator]) -> TensorDict:
        """A mini-batch of ``batch_size`` transitions of every seed, ``(batch_size,)`` with
        the group's agent layout ``(batch_size, n_seeds * agents_per_seed, ...)``; seed
        ``k``'s indices from ``generators[k]`` (``torch.randint`` over the filled rows)."""
        n = len(self)
        rows = torch.stack([torch.randint(n, (batch_size,), generator=g) for g in generators], 1)
        # Row r of seed k is row r * n_seeds + k of the storage flattened over seeds.
        flat_rows = (rows * self.n_seeds + self._seed_column).view(-1)
        filled = self.storage.get(slice(None))
        n_agents = self.n_seeds * self.agents_per_seed
        return TensorDict(
            {
                key: (leaf := filled.get(key))
                .view(n * self.n_seeds, -1)
                .index_select(0, flat_rows)
                .view(batch_size, n_agents, leaf.shape[-1])
                for key in TRANSITION_KEYS
            },
            batch_size=[batch_size],
        )

    def seed_state_dict(self, k: int) -> dict[str, Any]:
        """Seed ``k``'s transitions in storage order and the write count."""
        state: dict[str, Any] = {"n_written": self.n_written}
        if len(self):
            filled = self.storage.get(slice(None))
            for key in TRANSITION_KEYS:
                state[_flat_key(key)] = filled.get(key)[:, k].clone()
        return state

    def extend(self, transitions: Sequence[TensorDictBase]) -> None:
        """Store ``n`` transitions of every seed at once: ``transitions[k]`` is seed ``k``'s,
        a ``(n,)`` TensorDict with the :data:`TRANSITION_KEYS` entries
        ``(n, agents_per_seed, ...)`` (as :func:`random_transitions` makes them)."""
        n = int(transitions[0].batch_size[0])
        rows = TensorDict(
            {key: torch.stack([t.get(key) for t in transitions], dim=1) for key in TRANSITION_KEYS},
            batch_size=[n, self.n_seeds],
        )
        self.storage.set((self.n_written + torch.arange(n)) % self.storage.max_size, rows)
        self.n_written += n

    def load_seed_state_dicts(self, states: Sequence[Mapping[str, Any]]) -> None:
        """Inverse of :meth:`seed_state_dict` for every seed, in column order (the seeds
        must have written the same number of transitions)."""
        if len({int(s["n_written"]) for s in states}) > 1:
            raise ValueError("the seeds' replay storages hold different numbers of transitions")
        n_written = int(states[0]["n_written"])
        self.n_written = 0
        if n_written:
            stored = [
                TensorDict(
                    {key: s[_flat_key(key)] for key in TRANSITION_KEYS},
                    batch_size=s[_flat_key(OBSERVATION_KEY)].shape[:1],
                )
                for s in states
            ]
            self.extend(stored)  # rows back in storage order, from position 0
        self.n_written = n_written

    def last_actions(self, k: int, n: int) -> np.ndarray:
        """Seed ``k``'s last ``n`` stored actions, oldest first, ``(n, agents_per_seed,
        action_dim)``."""
        positions = torch.arange(self.n_written - n, self.n_written) % self.storage.max_size
        return self.storage.get(positions).get(ACTION_KEY)[:, k].numpy()

    def last_next_observation(self, k: int) -> np.ndarray:
        """Seed ``k``'s most recent stored next observation ``(agents_per_seed, obs_dim)``."""
        position = (self.n_written - 1) % self.storage.max_size
        return self.storage.get(position).get(("next", *OBSERVATION_KEY))[k].numpy()


class ArrayActor:
    """Exploration policy on arrays: TorchRL's actor network and the exploration module
    applied to a tensor sharing memory with a numpy array. Same maths as
    ``agents.policy`` (``TensorDictSequential(actor, noise)``) without building and
    routing a TensorDict per agent step (about 4x the network's cost at batch size 1)."""

    def __init__(self, agents: TD3Agents, obs_dim: int) -> None:
        self.net = agents.actor.module  # nn.Sequential(agent-group MLP, Tanh)
        self.noise = agents.noise
        self.shape = (agents.n_seeds, agents.agents_per_seed)
        self.obs = np.zeros((agents.n_seeds * agents.agents_per_seed, obs_dim), dtype=np.float32)
        self._obs_t = torch.from_numpy(self.obs)

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """``(n_seeds, agents_per_seed, action_dim)`` float32 actions in [-1, 1] for
        ``obs`` ``(n_seeds, agents_per_seed, obs_dim)``."""
        np.copyto(self.obs, obs.reshape(self.obs.shape))
        action = self.noise.add_noise(self.net(self._obs_t)).numpy()
        return action.reshape(*self.shape, action.shape[-1])
