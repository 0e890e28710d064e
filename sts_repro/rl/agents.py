"""Building the TD3 agent group of a set of seeds from the ``td3`` config: actors,
critics, exploration, the loss, Adam and the Polyak update.

The parts: the networks (:mod:`sts_repro.rl.networks`), the exploration noise
(:mod:`sts_repro.rl.noise`), the seed group's ``TD3Loss`` (:mod:`sts_repro.rl.td3_loss`)
and the group with its update and per-seed state (:mod:`sts_repro.rl.agent_group`).

Choices where the paper is silent (all in ``conf/td3``):

- hidden activation ReLU (MATLAB's default TD3 networks use ``reluLayer``; the paper
  only states the tanh output), Glorot-uniform weights and zero biases (the defaults of
  MATLAB's ``fullyConnectedLayer``);
- critic loss: squared error (Eq. 36), ``loss_function="l2"`` rather than TorchRL's
  default smooth-L1;
- exploration noise decay: MATLAB's rule :math:`\\sigma_{k+1} = \\max(\\sigma_{\\min},
  \\sigma_k (1 - d))` per agent step (:class:`~sts_repro.rl.noise.DecayingGaussianNoise`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.objectives import TD3Loss, ValueEstimators

from sts_repro.rl.agent_group import TD3Agents
from sts_repro.rl.networks import (
    ACTION_KEY,
    DONE_KEY,
    OBSERVATION_KEY,
    REWARD_KEY,
    STATE_ACTION_VALUE_KEY,
    TERMINATED_KEY,
    SeedActionsCritic,
    TD3ConfigError,
    action_spec,
    make_agent_network,
)
from sts_repro.rl.noise import DecayingGaussianNoise
from sts_repro.rl.seeds import SeedStreams
from sts_repro.rl.td3_loss import FusedSoftUpdate, SeedGroupTD3Loss


def make_actor(
    n_agents: int,
    obs_dim: int,
    action_dim: int,
    hidden: Sequence[int],
    activation: str = "relu",
    kind: str = "agent_group_mlp",
) -> TensorDictModule:
    """Deterministic actors :math:`a_j = \\tanh(\\mathrm{MLP}_j(s_j)) \\in [-1, 1]^{3}`.

    Reads ``("agents", "observation")`` ``(*B, n, obs_dim)``, writes
    ``("agents", "action")`` ``(*B, n, action_dim)``. The network is ``module[0]``.
    """
    net = make_agent_network(obs_dim, action_dim, n_agents, hidden, activation, kind)
    return TensorDictModule(
        nn.Sequential(net, nn.Tanh()), in_keys=[OBSERVATION_KEY], out_keys=[ACTION_KEY]
    )


CRITICS: tuple[str, ...] = ("independent", "centralised")
"""``td3.critic``: what each agent's critic sees besides its own observation."""


def make_critic(
    n_agents: int,
    obs_dim: int,
    action_dim: int,
    hidden: Sequence[int],
    activation: str = "relu",
    kind: str = "agent_group_mlp",
    critic: str = "independent",
    agents_per_seed: int | None = None,
) -> TensorDictModule:
    """Per-agent critic :math:`Q_j(s_j, a_j)` on its own observation and action (linear
    output), or with ``critic="centralised"`` :math:`Q_j(s_j, a_{seed})` on the actions of
    its seed's ``agents_per_seed`` agents (:class:`SeedActionsCritic`). With a
    centralised critic each actor's gradient flows through every critic of its seed (the
    actor loss is the mean of its seed's ``-Q_j``)."""
    if critic not in CRITICS:
        raise TD3ConfigError(f"td3.critic: unknown {critic!r}; use one of {', '.join(CRITICS)}")
    if critic == "independent":
        net = make_agent_network(obs_dim + action_dim, 1, n_agents, hidden, activation, kind)
    else:
        m = int(agents_per_seed or n_agents)
        if n_agents % m:
            raise TD3ConfigError(f"{n_agents} agents are not whole seeds of {m}")
        inner = make_agent_network(obs_dim + m * action_dim, 1, n_agents, hidden, activation, kind)
        net = SeedActionsCritic(inner, m)
    return TensorDictModule(
        net, in_keys=[OBSERVATION_KEY, ACTION_KEY], out_keys=[STATE_ACTION_VALUE_KEY]
    )


def make_td3_loss(
    actor: TensorDictModule,
    critic: TensorDictModule,
    spec: Bounded,
    *,
    smoothing_generators: Sequence[torch.Generator],
    agents_per_seed: int,
    gamma: float,
    policy_noise: float,
    noise_clip: float,
    num_critics: int = 2,
    loss_function: str = "l2",
    deactivate_vmap: bool = False,
) -> SeedGroupTD3Loss:
    """:class:`SeedGroupTD3Loss` on the agent-group keys, TD(0) target of discount ``gamma``."""
    loss = SeedGroupTD3Loss(
        actor,
        critic,
        smoothing_generators=smoothing_generators,
        agents_per_seed=agents_per_seed,
        policy_noise=policy_noise,
        noise_clip=noise_clip,
        action_spec=spec,
        num_qvalue_nets=num_critics,
        loss_function=loss_function,
        delay_actor=True,
        delay_qvalue=True,
        deactivate_vmap=deactivate_vmap,
    )
    loss.set_keys(
        action=ACTION_KEY,
        state_action_value=STATE_ACTION_VALUE_KEY,
        reward=REWARD_KEY,
        done=DONE_KEY,
        terminated=TERMINATED_KEY,
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
    return loss


@torch.no_grad()
def initialise_per_seed_(
    loss: TD3Loss, generators: Sequence[torch.Generator], agents_per_seed: int
) -> None:
    """Glorot-uniform weights and zero biases of every actor and critic, each seed's
    agents drawn from that seed's generator.

    The network constructors and ``TD3Loss`` (which re-draws its critic copies) initialise
    from torch's global generator; this replaces all of it, so a seed's initial weights
    are the same numbers in a group of any size. Parameters are visited in one fixed
    order, each seed's block drawn whole. The targets are left to the caller (a
    ``SoftUpdate`` built afterwards copies them).
    """
    for params, agent_dim in ((loss.actor_network_params, 0), (loss.qvalue_network_params, 1)):
        for key in params.keys(True, True):
            param = params.get(key)
            is_bias = any(str(part).startswith("bias") for part in key)
            # Weights are (.., in, out) or (.., out, in): the fan sum is the same.
            bound = math.sqrt(6.0 / (param.shape[-2] + param.shape[-1]))
            for k, generator in enumerate(generators):
                block = param.narrow(agent_dim, k * agents_per_seed, agents_per_seed)
                if is_bias:
                    block.zero_()
                else:
                    draw = torch.empty(block.shape, dtype=block.dtype)
                    block.copy_(draw.uniform_(-bound, bound, generator=generator))


def make_exploration(
    cfg: Mapping[str, Any], spec: Bounded, streams: Sequence[SeedStreams]
) -> DecayingGaussianNoise:
    """The exploration noise of the ``td3.exploration`` node, each seed's draws from its
    exploration generator."""
    return DecayingGaussianNoise(
        spec,
        sigma_init=float(cfg["sigma"]),
        decay_rate=float(cfg["decay_rate"]),
        sigma_min=float(cfg["sigma_min"]),
        generators=[s.exploration for s in streams],
    )


def _adam(params, lr: float) -> torch.optim.Adam:
    # fused=True: one kernel for all tensors of an agent group (CPU supported since torch 2.4).
    return torch.optim.Adam(list(params), lr=lr, fused=True)


def build_td3(
    cfg: Mapping[str, Any],
    seeds: Sequence[int],
    agents_per_seed: int,
    obs_dim: int,
    action_dim: int,
) -> TD3Agents:
    """Build the agent group of ``seeds``: actors, critics, exploration, the loss, Adam
    optimizers and ``SoftUpdate``, every seed initialised from its own generator.

    Parameters
    ----------
    cfg : mapping
        The ``td3`` config node (``conf/td3/paper.yaml``, typed by
        :class:`sts_repro.config.TD3Config`).
    seeds : sequence of int
        The seeds of the group, in agent-block order.
    agents_per_seed, obs_dim, action_dim : int
        Sizes of one seed's agents (3 agents, 6 observations, 3 actions in the paper).
    """
    hidden = list(cfg["actor_hidden"])
    critic_hidden = list(cfg["critic_hidden"])
    activation = str(cfg["activation"])
    kind = str(cfg["network"])
    policy_delay = int(cfg["policy_delay"])
    if policy_delay < 1:
        raise TD3ConfigError(f"td3.policy_delay must be >= 1, got {policy_delay}")
    if not seeds:
        raise TD3ConfigError("an agent group needs at least one seed")
    streams = [SeedStreams.from_seed(seed) for seed in seeds]
    n_agents = len(streams) * int(agents_per_seed)
    spec = action_spec(n_agents, action_dim)
    actor = make_actor(n_agents, obs_dim, action_dim, hidden, activation, kind)
    critic = make_critic(
        n_agents,
        obs_dim,
        action_dim,
        critic_hidden,
        activation,
        kind,
        critic=str(cfg.get("critic", "independent")),
        agents_per_seed=int(agents_per_seed),
    )
    noise = make_exploration(cfg["exploration"], spec, streams)
    policy = TensorDictSequential(actor, noise)
    loss = make_td3_loss(
        actor,
        critic,
        spec,
        smoothing_generators=[s.smoothing for s in streams],
        agents_per_seed=agents_per_seed,
        gamma=float(cfg["gamma"]),
        policy_noise=float(cfg["target_policy_noise"]),
        noise_clip=float(cfg["target_noise_clip"]),
        num_critics=int(cfg["num_critics"]),
        loss_function=str(cfg["loss_function"]),
        deactivate_vmap=bool(cfg["deactivate_vmap"]),
    )
    initialise_per_seed_(loss, [s.init for s in streams], agents_per_seed)
    # SoftUpdate's constructor copies the parameters into the targets (its init_).
    target_updater = FusedSoftUpdate(loss, tau=float(cfg["tau"]))
    actor_optim = _adam(loss.actor_network_params.values(True, True), float(cfg["actor_lr"]))
    critic_optim = _adam(loss.qvalue_network_params.values(True, True), float(cfg["critic_lr"]))
    return TD3Agents(
        actor=actor,
        policy=policy,
        noise=noise,
        loss=loss,
        actor_optim=actor_optim,
        critic_optim=critic_optim,
        target_updater=target_updater,
        policy_delay=policy_delay,
        streams=streams,
        agents_per_seed=int(agents_per_seed),
    )
