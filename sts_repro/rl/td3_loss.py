"""The seed group's TD3 loss: TorchRL's ``TD3Loss`` with per-seed smoothing noise and
per-seed losses, both critics in one forward, and a fused Polyak update.

The critic loss is the squared TD error (Eq. 36), ``loss_function="l2"`` rather than
TorchRL's default smooth-L1 (``conf/td3``). The loss is built by
:func:`sts_repro.rl.agents.make_td3_loss`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.objectives import SoftUpdate, TD3Loss

from sts_repro.rl.networks import (
    ACTION_KEY,
    AGENTS,
    OBSERVATION_KEY,
    STATE_ACTION_VALUE_KEY,
    AgentGroupMLP,
    SeedActionsCritic,
    stacked_agent_mlp_forward,
)
from sts_repro.rl.seeds import seedwise_standard_normal

TARGET_NOISE_KEY = (AGENTS, "target_noise")
"""Where :class:`SeedGroupTD3Loss` passes the target-policy smoothing noise to the actor."""


class SeedGroupTD3Loss(TD3Loss):
    """TorchRL's ``TD3Loss`` for an agent group of several seeds.

    Two changes, both so that a seed's update does not depend on the other seeds:

    - **Target-policy smoothing noise per seed.** ``TD3Loss.value_loss`` draws it with
      ``torch.randn_like`` from torch's global generator, with no hook to pass another
      generator. Here that draw is switched off (``policy_noise=0``: the draw times zero is
      an exact zero) and :meth:`value_loss` draws the noise from the seeds' own generators,
      clipped as ``TD3Loss`` clips it, :math:`\\mathrm{clip}(\\sigma \\epsilon, -c, c)`. It
      reaches the target actor through the batch, as ``("next", "agents",
      "target_noise")``: the loss's actor is the actor followed by a module adding that
      key to the action (in a ``TensorDictSequential(partial_tolerant=True)``, which skips
      the module where the key is absent, as in :meth:`actor_loss`). ``TD3Loss`` then
      clamps to the action box, so the target action is TD3's
      :math:`\\mathrm{clip}(\\mu_{\\theta'}(s') + \\mathrm{clip}(\\sigma\\epsilon, -c, c), -1, 1)`.
    - **Losses per seed.** :meth:`value_loss` and :meth:`actor_loss` return a
      ``(n_seeds,)`` tensor: each seed's mean over the batch and its agents
      (``TD3Loss`` with ``reduction="none"``, reduced here).
    - **Both critics in one forward** (``td3.network=agent_group_mlp``). ``TD3Loss``
      evaluates its critics through ``_vmap_qvalue_network00``: ``vmap`` over the
      stacked critic parameters, or with ``deactivate_vmap`` a Python loop that swaps
      each critic's parameters into the module. Here that function is
      :func:`stacked_agent_mlp_forward`: critic :math:`c` of agent :math:`j` is one more
      agent of the group, so every layer of both critics is one ``baddbmm``, as in the
      plain-PyTorch benchmark. Same maths, same parameters (``TD3Loss``'s own stacked
      ones), about a tenth of an update less at five seeds (``make bench``).

    Parameters
    ----------
    actor, critic : the agent-group actor and critic (``n_seeds * agents_per_seed`` agents).
    smoothing_generators : one generator per seed, in agent-block order.
    agents_per_seed : agents of one seed (3).
    policy_noise, noise_clip : :math:`\\sigma` and :math:`c` of the smoothing noise.
    **kwargs : the other ``TD3Loss`` arguments.
    """

    def __init__(
        self,
        actor: TensorDictModule,
        critic: TensorDictModule,
        *,
        smoothing_generators: Sequence[torch.Generator],
        agents_per_seed: int,
        policy_noise: float,
        noise_clip: float,
        **kwargs: Any,
    ) -> None:
        add_target_noise = TensorDictModule(
            torch.add, in_keys=[ACTION_KEY, TARGET_NOISE_KEY], out_keys=[ACTION_KEY]
        )
        super().__init__(
            TensorDictSequential(actor, add_target_noise, partial_tolerant=True),
            critic,
            policy_noise=0.0,
            noise_clip=0.0,
            reduction="none",
            **kwargs,
        )
        self.smoothing_generators = list(smoothing_generators)
        self.agents_per_seed = int(agents_per_seed)
        self.smoothing_std = float(policy_noise)
        self.smoothing_clip = float(noise_clip)

    def _make_vmap(self) -> None:
        super()._make_vmap()
        if _critic_agent_net(self.qvalue_network.module) is not None:
            self._vmap_qvalue_network00 = self._stacked_critics

    def _stacked_critics(self, td: TensorDictBase, params: TensorDictBase) -> TensorDictBase:
        """Every critic of ``params`` (stacked on dim 0) on ``td`` (``(C, *B)``), in one
        :func:`stacked_agent_mlp_forward`; ``TD3Loss``'s ``_vmap_qvalue_network00``."""
        module = self.qvalue_network.module
        net = _critic_agent_net(module)
        prefix = ("module", "net") if isinstance(module, SeedActionsCritic) else ("module",)
        layers = [
            (params.get((*prefix, "weights", str(i))), params.get((*prefix, "biases", str(i))))
            for i in range(len(net.weights))
        ]
        inputs = (td.get(OBSERVATION_KEY), td.get(ACTION_KEY))
        if isinstance(module, SeedActionsCritic):
            inputs = module.inputs(*inputs)
        value = stacked_agent_mlp_forward(layers, torch.cat(inputs, -1), net.activation)
        return TensorDict({STATE_ACTION_VALUE_KEY: value}, batch_size=td.batch_size)

    def per_seed_mean(self, loss: torch.Tensor) -> torch.Tensor:
        """``(*B, n_agents)`` elementwise loss -> ``(n_seeds,)`` per-seed means."""
        n_seeds = len(self.smoothing_generators)
        return loss.reshape(-1, n_seeds, self.agents_per_seed).mean(dim=(0, 2))

    def value_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """Both critics' squared TD error, per seed; metadata as ``TD3Loss``'s."""
        action = tensordict.get(ACTION_KEY)
        epsilon = seedwise_standard_normal(action.shape, self.smoothing_generators, action.dtype)
        noise = (epsilon * self.smoothing_std).clamp_(-self.smoothing_clip, self.smoothing_clip)
        tensordict = tensordict.clone(False)
        tensordict.set(("next", *TARGET_NOISE_KEY), noise)
        loss, metadata = super().value_loss(tensordict)
        return self.per_seed_mean(loss), metadata

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """:math:`-Q_{\\varphi_1}(s, \\mu_\\theta(s))` through the first critic's detached
        parameters, per seed.

        ``TD3Loss.actor_loss`` computes the same loss by evaluating every critic and keeping
        the first: a second critic's forward and, in the backward pass, a backward of zeros
        through it, about a tenth of an update. This evaluates the first critic only, with
        ``TD3Loss``'s own functional parameters and critic function.
        """
        td = tensordict.select(*self.actor_network.in_keys, strict=False)
        with self.actor_network_params.to_module(self.actor_network):
            td = self.actor_network(td)
        first_critic = self.qvalue_network_params.detach()[:1]
        td = td.select(*self.qvalue_network.in_keys, strict=False).unsqueeze(0)
        td = self._vmap_qvalue_network00(td, first_critic)
        value = td.get(self.tensor_keys.state_action_value)[0].squeeze(-1)
        return self.per_seed_mean(-value), {"state_action_value_actor": value.detach()}


def _critic_agent_net(module: nn.Module) -> AgentGroupMLP | None:
    """The :class:`AgentGroupMLP` of a critic module, or None (``multiagent_mlp``)."""
    if isinstance(module, SeedActionsCritic):
        module = module.net
    return module if isinstance(module, AgentGroupMLP) else None


class FusedSoftUpdate(SoftUpdate):
    """TorchRL's :class:`SoftUpdate` with its step as one ``foreach`` lerp.

    Same rule, :math:`\\varphi' \\leftarrow \\varphi' + \\tau (\\varphi - \\varphi')` for
    every target tensor; the parent walks its source and target TensorDicts on each call,
    which costs several times the arithmetic for these few small tensors. The pairs are
    collected once (parameters are updated in place by the optimizers and by
    ``load_state_dict``, so the views stay valid).
    """

    def __init__(self, loss_module: TD3Loss, *, tau: float) -> None:
        super().__init__(loss_module, tau=tau)
        self._src: list[torch.Tensor] = []
        self._tgt: list[torch.Tensor] = []
        for key in self._sources.keys(True, True):
            k = key if isinstance(key, tuple) else (key,)
            self._src.append(self._sources.get(k).data)
            self._tgt.append(self._targets.get(("target_" + k[0], *k[1:])).data)

    @torch.no_grad()
    def step(self) -> None:
        torch._foreach_lerp_(self._tgt, self._src, 1.0 - self.eps)
