"""The agent group of one or more seeds: one TD3 update of all of them, and each seed's
slice of the group (its actor, its checkpoint state).

**Seeds in one group.** ``K`` seeds train as one group of ``K x 3`` agents, seed ``k``'s
agents at indices ``3k .. 3k + 2`` of the agent dimension (the vectorised seeds of JAX RL
code, with TorchRL's agent dimension in place of ``vmap``). Nothing couples two seeds:

- every random draw of a seed comes from its own generators
  (:class:`~sts_repro.rl.seeds.SeedStreams`): initial weights, exploration noise, target
  smoothing noise (:class:`SeedGroupTD3Loss`) and, in the training loop, its mini-batch
  indices;
- each loss is the **sum over seeds of each seed's own mean** over its batch and its three
  agents, so a seed's gradient is the one it would get training alone (not ``1/K`` of it);
- Adam is elementwise: an element's update depends on its own gradient history only. Its
  step count, the one state it keeps per tensor rather than per element, is the same for
  every seed because the seeds update in lockstep (the training loop groups only seeds
  that have taken the same number of agent steps). So each seed's Adam update is the one
  it would get alone, with the same ``lr`` and ``eps`` (no rescaling is needed, because
  the loss is not averaged over seeds);
- the Polyak target update is elementwise too.

A seed's run therefore equals its run alone up to floating-point rounding: the batched
matrix products and reductions of a larger group may sum in another order
(``tests/test_rl_seed_group.py`` measures how close).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.objectives import SoftUpdate

from sts_repro.rl.noise import DecayingGaussianNoise
from sts_repro.rl.seeds import SeedStreams
from sts_repro.rl.td3_loss import SeedGroupTD3Loss

# Where the agent dimension is in each parameter group of the loss's state dict: the
# actor's weights are (n_agents, ...), the critics' (num_critics, n_agents, ...).
_AGENT_DIM = {
    "actor_network_params": 0,
    "target_actor_network_params": 0,
    "qvalue_network_params": 1,
    "target_qvalue_network_params": 1,
}


def _agent_dim(key: str) -> int | None:
    return _AGENT_DIM.get(key.split(".", 1)[0])


def _optimizer_block(
    optim: torch.optim.Optimizer, dim: int, block: Any
) -> dict[int, dict[str, torch.Tensor]]:
    # Adam's per-element moments are sliced like their parameters; its step count is one
    # scalar per tensor, the same for every seed of the group.
    return {
        i: {name: v.clone() if v.ndim == 0 else block(v, dim) for name, v in state.items()}
        for i, state in optim.state_dict()["state"].items()
    }


def _load_optimizer_blocks(
    optim: torch.optim.Optimizer,
    blocks: Sequence[Mapping[int, Mapping[str, torch.Tensor]]],
    dim: int,
) -> None:
    state = {}
    for i, first in blocks[0].items():
        merged = {}
        for name, value in first.items():
            parts = [b[i][name] for b in blocks]
            if value.ndim == 0:
                if any(not torch.equal(p, value) for p in parts):
                    raise ValueError(f"optimizer state {name!r} differs between the seeds")
                merged[name] = value
            else:
                merged[name] = torch.cat(parts, dim)
        state[i] = merged
    optim.load_state_dict({"state": state, "param_groups": optim.state_dict()["param_groups"]})


@dataclass
class TD3Agents:
    """Everything one TD3 update of a seed group needs, built once.

    Attributes
    ----------
    actor : TensorDictModule
        The deterministic actor group, ``n_seeds * agents_per_seed`` agents (each seed's
        trained artefact: :meth:`actor_state_dict`).
    policy : TensorDictSequential
        ``actor`` followed by :attr:`noise`: the exploration policy.
    noise : DecayingGaussianNoise
    loss : SeedGroupTD3Loss
        Holds actor/critic parameters and their target copies.
    actor_optim, critic_optim : torch.optim.Adam
    target_updater : SoftUpdate
        Polyak update :math:`\\varphi' \\leftarrow \\xi\\varphi + (1-\\xi)\\varphi'` of
        all target parameters.
    policy_delay : int
        Actor and target updates happen every ``policy_delay``-th critic update (TD3's
        delayed policy update; TD3Loss does not delay anything itself).
    streams : list of SeedStreams
        Each seed's generators, in agent-block order.
    agents_per_seed : int
    """

    actor: TensorDictModule
    policy: TensorDictSequential
    noise: DecayingGaussianNoise
    loss: SeedGroupTD3Loss
    actor_optim: torch.optim.Optimizer
    critic_optim: torch.optim.Optimizer
    target_updater: SoftUpdate
    policy_delay: int
    streams: list[SeedStreams]
    agents_per_seed: int
    n_updates: int = 0

    @property
    def n_seeds(self) -> int:
        return len(self.streams)

    def update(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor | None]:
        """One TD3 gradient step on a sampled batch of every seed.

        Returns ``(loss_qvalue, loss_actor or None)``, each ``(n_seeds,)``.

        Every call updates both critics on
        :math:`y = r + \\gamma (1 - d) \\min_i Q_{\\varphi_i'}(s', \\tilde a)`,
        :math:`\\tilde a = \\mathrm{clip}(\\mu_{\\theta'}(s') + \\mathrm{clip}(\\epsilon, -c, c),
        -1, 1)`; every ``policy_delay``-th call also
        updates the actor on :math:`-Q_{\\varphi_1}(s, \\mu_\\theta(s))` and soft-updates
        every target. Off-delay calls run only the value loss, so they do not pay for an
        actor loss they would discard. The seeds' losses are summed, each seed's its own
        mean (see the module docstring for why that and Adam make each seed's step the one
        it would take alone).
        """
        update_actor = self.n_updates % self.policy_delay == self.policy_delay - 1
        self.n_updates += 1
        # TD3Loss's two halves are called directly: forward() would compute both on every
        # call and wrap them (and a priority key) in a new TensorDict.
        loss_q, _ = self.loss.value_loss(batch)
        self.critic_optim.zero_grad(set_to_none=True)
        if not update_actor:
            loss_q.sum().backward()
            self.critic_optim.step()
            return loss_q.detach(), None
        loss_a, _ = self.loss.actor_loss(batch)
        self.actor_optim.zero_grad(set_to_none=True)
        # One backward: the actor loss reads the critics through detached parameters, so
        # its gradient reaches only the actor; no optimizer may step before both backward
        # passes (the actor's graph holds the critic weights).
        (loss_q.sum() + loss_a.sum()).backward()
        self.critic_optim.step()
        self.actor_optim.step()
        self.target_updater.step()
        return loss_q.detach(), loss_a.detach()

    def _block(self, k: int) -> Any:
        per_seed = self.agents_per_seed
        return lambda t, dim: t.narrow(dim, k * per_seed, per_seed).clone()

    def actor_state_dict(self, k: int) -> dict[str, torch.Tensor]:
        """Seed ``k``'s actor (its ``agents_per_seed`` agents) as a state dict: ``policy.pt``."""
        block = self._block(k)
        return {key: block(v, 0) for key, v in self.actor.state_dict().items()}

    def seed_state_dict(self, k: int) -> dict[str, Any]:
        """Seed ``k``'s slice of the group: its networks and targets, its Adam moments, the
        noise std, the update count and its generators."""
        block = self._block(k)
        params = {
            key: block(v, _agent_dim(key))
            for key, v in self.loss.state_dict().items()
            if _agent_dim(key) is not None
        }
        return {
            "params": params,
            "actor_optim": _optimizer_block(self.actor_optim, 0, block),
            "critic_optim": _optimizer_block(self.critic_optim, 1, block),
            "sigma": float(self.noise.sigma),
            "n_updates": self.n_updates,
            "streams": self.streams[k].state_dict(),
        }

    def load_seed_state_dicts(self, states: Sequence[Mapping[str, Any]]) -> None:
        """Inverse of :meth:`seed_state_dict` for every seed, in agent-block order.

        The seeds must be at the same point (noise std, update count, Adam step): the
        group updates them in lockstep.
        """
        if len(states) != self.n_seeds:
            raise ValueError(f"{len(states)} seed states for a group of {self.n_seeds} seeds")
        for name in ("sigma", "n_updates"):
            if len({s[name] for s in states}) > 1:
                raise ValueError(f"the seeds' {name} differ: they cannot share a group")
        merged = self.loss.state_dict()
        for key in states[0]["params"]:
            merged[key] = torch.cat([s["params"][key] for s in states], _agent_dim(key))
        self.loss.load_state_dict(merged)
        _load_optimizer_blocks(self.actor_optim, [s["actor_optim"] for s in states], 0)
        _load_optimizer_blocks(self.critic_optim, [s["critic_optim"] for s in states], 1)
        self.noise.sigma.fill_(states[0]["sigma"])
        self.n_updates = int(states[0]["n_updates"])
        for streams, state in zip(self.streams, states, strict=True):
            streams.load_state_dict(state["streams"])
