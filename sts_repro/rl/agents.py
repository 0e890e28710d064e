"""TD3 gain-scheduling agents (hip, knee, ankle) of one or more seeds as one TorchRL agent group.

Each joint type has its own agent: an actor :math:`\\mu_{\\theta_j}` and two critics
:math:`Q_{\\varphi_{j,1}}, Q_{\\varphi_{j,2}}`, none of their parameters shared with the
other agents (paper, Section 3.4: "three independent agents"). TorchRL holds the agents in
one ``("agents",)`` group so that a single :class:`~torchrl.objectives.TD3Loss` call
updates all of them with batched matrix products; the agent dimension is a batch
dimension of every weight, so the agents stay mathematically independent:

.. math::

    h^{(j)}_{l+1} = \\sigma\\big(h^{(j)}_l W^{(j)}_l + b^{(j)}_l\\big), \\qquad
    \\mu_{\\theta_j}(s) = \\tanh\\big(h^{(j)}_L W^{(j)}_L + b^{(j)}_L\\big) \\in [-1, 1]^3 .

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

Keys (TorchRL's multi-agent convention): ``("agents", "observation")`` ``(*B, n, 6)``,
``("agents", "action")`` ``(*B, n, 3)``, ``("agents", "reward" | "done" | "terminated")``
``(*B, n, 1)``, ``("agents", "state_action_value")`` ``(*B, n, 1)``, ``n = 3K``.

Choices where the paper is silent (all in ``conf/td3``):

- hidden activation ReLU (MATLAB's default TD3 networks use ``reluLayer``; the paper
  only states the tanh output), Glorot-uniform weights and zero biases (the defaults of
  MATLAB's ``fullyConnectedLayer``);
- critic loss: squared error (Eq. 36), ``loss_function="l2"`` rather than TorchRL's
  default smooth-L1;
- exploration noise decay: MATLAB's rule :math:`\\sigma_{k+1} = \\max(\\sigma_{\\min},
  \\sigma_k (1 - d))` per agent step (:class:`DecayingGaussianNoise`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.modules import AdditiveGaussianModule, MultiAgentMLP
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from sts_repro.rl.seeds import SeedStreams, seedwise_standard_normal

AGENTS = "agents"
OBSERVATION_KEY = (AGENTS, "observation")
ACTION_KEY = (AGENTS, "action")
REWARD_KEY = (AGENTS, "reward")
DONE_KEY = (AGENTS, "done")
TERMINATED_KEY = (AGENTS, "terminated")
STATE_ACTION_VALUE_KEY = (AGENTS, "state_action_value")

NETWORK_KINDS = ("agent_group_mlp", "multiagent_mlp")
_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
# In place: baddbmm's backward does not need its output, the activation's does.
_ACTIVATIONS_INPLACE = {"relu": torch.relu_, "tanh": torch.tanh_, "elu": nn.functional.elu_}


class TD3ConfigError(ValueError):
    """A ``td3`` config value is out of range or not one of the known names."""


def agent_mlp_forward(
    layers: Sequence[tuple[torch.Tensor, torch.Tensor]], h: torch.Tensor, activation: str = "relu"
) -> torch.Tensor:
    """Independent per-agent MLPs, one ``baddbmm`` per layer (linear output).

    :math:`h^{(j)}_{l+1} = \\sigma(h^{(j)}_l W^{(j)}_l + b^{(j)}_l)` on every layer but the
    last, which has no activation. The forward of training (:class:`AgentGroupMLP`) and
    of the plain-PyTorch benchmark; :func:`agent_mlp_forward_numpy` is the same network
    in numpy for inference.

    Parameters
    ----------
    layers : ``[(W (n_agents, in, out), b (n_agents, 1, out)), ...]``, input layer first.
    h : ``(n_agents, batch, in)``; the agent dimension is ``baddbmm``'s batch dimension.
    activation : hidden activation, ``relu``, ``tanh`` or ``elu``.

    Returns
    -------
    ``(n_agents, batch, out)``
    """
    activate_ = _ACTIVATIONS_INPLACE[activation]
    last = len(layers) - 1
    for i, (w, b) in enumerate(layers):
        h = torch.baddbmm(b, h, w)
        if i < last:
            h = activate_(h)
    return h


def stacked_agent_mlp_forward(
    layers: Sequence[tuple[torch.Tensor, torch.Tensor]], x: torch.Tensor, activation: str = "relu"
) -> torch.Tensor:
    """Several parameter sets of one agent group (TD3's critics) in one forward.

    Parameter set :math:`c` of agent :math:`j` is agent :math:`(c, j)` of a group of
    :math:`C n` agents, so one ``baddbmm`` per layer evaluates every set on its own copy
    of the input: :math:`Q_{c}^{(j)}(x^{(j)}_c)` with the law of
    :func:`agent_mlp_forward`.

    Parameters
    ----------
    layers : ``[(W (C, n, in, out), b (C, n, 1, out)), ...]``, input layer first
        (TorchRL's stacked functional parameters of the critics).
    x : ``(C, *B, n, in)``.

    Returns
    -------
    ``(C, *B, n, out)``
    """
    sets, n, width = x.shape[0], x.shape[-2], x.shape[-1]
    lead = x.shape[1:-2]
    h = x.reshape(sets, -1, n, width).transpose(1, 2).reshape(sets * n, -1, width)
    flat = [(w.flatten(0, 1), b.flatten(0, 1)) for w, b in layers]
    out = agent_mlp_forward(flat, h, activation)
    out = out.reshape(sets, n, -1, out.shape[-1]).transpose(1, 2)
    return out.reshape(sets, *lead, n, out.shape[-1])


def agent_mlp_forward_numpy(
    layers: Sequence[tuple[np.ndarray, np.ndarray]], h: np.ndarray, activation: str = "relu"
) -> np.ndarray:
    """:func:`agent_mlp_forward` in numpy (float32 in, float32 out), for inference.

    A second implementation, not a call into the torch one, for two reasons: the
    evaluation's gain scheduler calls it at 50 Hz, where the numpy forward of three
    6-128-128-3 agents at batch size 1 took 12 us against 25 us for
    :func:`agent_mlp_forward` on one torch thread; and the two libraries sum the matrix
    products in different orders, so their outputs agree to float32 rounding (2e-7 after
    the tanh), not bit for bit, and the evaluated controller's numbers are this one's
    (``tests/test_rl_agents.py`` checks the agreement).

    Parameters
    ----------
    layers : ``[(W (n_agents, in, out), b (n_agents, 1, out)), ...]``, input layer first.
    h : ``(n_agents, batch, in)``.
    activation : hidden activation, ``relu``, ``tanh`` or ``elu``.
    """
    last = len(layers) - 1
    for i, (w, b) in enumerate(layers):
        h = np.matmul(h, w)
        h += b
        if i < last:
            if activation == "relu":
                np.maximum(h, 0.0, out=h)
            elif activation == "tanh":
                np.tanh(h, out=h)
            else:  # elu
                np.copyto(h, np.where(h > 0, h, np.expm1(np.minimum(h, 0.0))))
    return h


class AgentGroupMLP(nn.Module):
    """Independent MLPs of ``n_agents`` agents evaluated with one ``baddbmm`` per layer.

    Layer ``l`` holds ``weight_l`` ``(n_agents, in, out)`` and ``bias_l``
    ``(n_agents, 1, out)``; agent ``j`` sees only its own inputs and weights:
    :math:`h^{(j)}_{l+1} = \\sigma(h^{(j)}_l W^{(j)}_l + b^{(j)}_l)`. Same role as
    ``MultiAgentMLP(centralized=False, share_params=False)``, without its per-call
    ``vmap`` over agents and parameter swapping (see
    :func:`sts_repro.bench.td3.bench_update`).

    Parameters
    ----------
    in_features, out_features : int
        Per-agent input and output sizes.
    n_agents : int
        Number of agents (the agent dimension is ``-2`` of inputs and outputs).
    hidden : sequence of int
        Hidden layer widths.
    activation : str
        Hidden activation: ``relu``, ``tanh`` or ``elu``.
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        n_agents: int,
        hidden: Sequence[int],
        activation: str = "relu",
    ) -> None:
        super().__init__()
        if activation not in _ACTIVATIONS:
            raise TD3ConfigError(
                f"td3.activation: unknown {activation!r}; use one of {', '.join(_ACTIVATIONS)}"
            )
        self.n_agents = int(n_agents)
        self.in_features = int(in_features)
        self.out_features = int(out_features)
        self.activation = activation
        sizes = [self.in_features, *map(int, hidden), self.out_features]
        self.weights = nn.ParameterList(
            nn.Parameter(torch.empty(self.n_agents, fan_in, fan_out))
            for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True)
        )
        self.biases = nn.ParameterList(
            nn.Parameter(torch.zeros(self.n_agents, 1, fan_out)) for fan_out in sizes[1:]
        )
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Glorot-uniform weights, zero biases (MATLAB ``fullyConnectedLayer`` defaults)."""
        with torch.no_grad():
            for w, b in zip(self.weights, self.biases, strict=True):
                bound = math.sqrt(6.0 / (w.shape[1] + w.shape[2]))
                w.uniform_(-bound, bound)
                b.zero_()

    def layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``[(W (n_agents, in, out), b (n_agents, 1, out)), ...]`` detached, input first."""
        return [(w.detach(), b.detach()) for w, b in zip(self.weights, self.biases, strict=True)]

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = torch.cat(inputs, -1) if len(inputs) > 1 else inputs[0]
        lead = x.shape[:-2]
        # (..., n_agents, in) -> (n_agents, batch, in): the agent dim is bmm's batch dim.
        h = x.reshape(-1, self.n_agents, x.shape[-1]).transpose(0, 1)
        layers = list(zip(self.weights, self.biases, strict=True))
        h = agent_mlp_forward(layers, h, self.activation)
        return h.transpose(0, 1).reshape(*lead, self.n_agents, h.shape[-1])


def _glorot_multiagent_mlp_(net: MultiAgentMLP) -> None:
    # MultiAgentMLP stores nn.Linear weights stacked over agents: (n_agents, out, in).
    with torch.no_grad():
        for key, p in net.params.items(include_nested=True, leaves_only=True):
            name = key[-1] if isinstance(key, tuple) else key
            if name == "weight":
                bound = math.sqrt(6.0 / (p.shape[-1] + p.shape[-2]))
                p.uniform_(-bound, bound)
            elif name == "bias":
                p.zero_()


def multiagent_mlp_layers(net: MultiAgentMLP) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The layers of a ``MultiAgentMLP`` as ``[(W (n, in, out), b (n, 1, out)), ...]``."""
    flat = net.params.flatten_keys(".")
    keys = sorted(
        (k for k in flat.keys() if k.endswith(".weight") or k == "weight"),
        key=lambda k: [int(s) if s.isdigit() else s for s in k.split(".")],
    )
    out = []
    for k in keys:
        w = flat[k].detach()
        b = flat[k[: -len("weight")] + "bias"].detach()
        out.append((w.transpose(-1, -2), b.unsqueeze(-2)))
    return out


def make_agent_network(
    in_features: int,
    out_features: int,
    n_agents: int,
    hidden: Sequence[int],
    activation: str = "relu",
    kind: str = "agent_group_mlp",
) -> nn.Module:
    """Per-agent (decentralized, unshared) MLP for the agent group.

    ``kind="agent_group_mlp"`` builds :class:`AgentGroupMLP`;
    ``kind="multiagent_mlp"`` builds TorchRL's
    ``MultiAgentMLP(centralized=False, share_params=False)``. Both use Glorot-uniform
    weights and zero biases, map ``(*B, n_agents, in)`` to ``(*B, n_agents, out)`` and
    concatenate several inputs on the last dimension.
    """
    if kind == "agent_group_mlp":
        return AgentGroupMLP(in_features, out_features, n_agents, hidden, activation)
    if kind == "multiagent_mlp":
        if activation not in _ACTIVATIONS:
            raise TD3ConfigError(
                f"td3.activation: unknown {activation!r}; use one of {', '.join(_ACTIVATIONS)}"
            )
        net = MultiAgentMLP(
            n_agent_inputs=in_features,
            n_agent_outputs=out_features,
            n_agents=n_agents,
            centralized=False,
            share_params=False,
            depth=len(hidden),
            num_cells=list(map(int, hidden)),
            activation_class=_ACTIVATIONS[activation],
        )
        _glorot_multiagent_mlp_(net)
        return net
    raise TD3ConfigError(f"td3.network: unknown {kind!r}; use one of {', '.join(NETWORK_KINDS)}")


def network_layers(net: nn.Module) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Batched layers ``[(W (n, in, out), b (n, 1, out)), ...]`` of either network kind."""
    if isinstance(net, AgentGroupMLP):
        return net.layers()
    if isinstance(net, MultiAgentMLP):
        return multiagent_mlp_layers(net)
    raise TypeError(f"not an agent-group network: {type(net).__name__}")


def action_spec(n_agents: int, action_dim: int) -> Bounded:
    """Leaf action spec: ``[-1, 1]^{n_agents x action_dim}`` (Eq. 26)."""
    return Bounded(low=-1.0, high=1.0, shape=(n_agents, action_dim), dtype=torch.float32)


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


class SeedActionsCritic(nn.Module):
    """A centralised critic's input: agent ``j`` of a seed sees its own observation and
    the actions of all ``agents_per_seed`` agents of its seed (never another seed's),

    .. math:: Q_j\\big(s_j, [a_1, \\dots, a_m]\\big),

    so that it can resolve how the other joints' gains move its own return (the agents
    are coupled through the dynamics). ``net`` maps ``obs_dim + m * action_dim`` per agent.
    """

    def __init__(self, net: nn.Module, agents_per_seed: int) -> None:
        super().__init__()
        self.net = net
        self.agents_per_seed = int(agents_per_seed)

    def inputs(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Each agent's observation and the actions of its seed's agents."""
        *lead, n, a = action.shape
        m = self.agents_per_seed
        seeds = n // m
        joint = action.reshape(*lead, seeds, 1, m * a).expand(*lead, seeds, m, m * a)
        return observation, joint.reshape(*lead, n, m * a)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(*self.inputs(observation, action))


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


class DecayingGaussianNoise(AdditiveGaussianModule):
    """Additive Gaussian exploration with MATLAB's multiplicative std decay.

    :math:`a = \\mathrm{clip}(\\mu(s) + \\sigma_k \\epsilon, -1, 1)`, :math:`\\epsilon \\sim
    \\mathcal{N}(0, I)`, and after each agent step :math:`\\sigma_{k+1} = \\max(\\sigma_{\\min},
    \\sigma_k (1 - d))` (MATLAB ``GaussianActionNoise``: ``StandardDeviationDecayRate``,
    ``StandardDeviationMin``). TorchRL's :meth:`AdditiveGaussianModule.step` anneals
    linearly instead, so :meth:`step` is replaced (and the projection onto the action
    box is a clamp). :math:`\\epsilon` of each seed's agents comes from that seed's
    generator (``generators``, one per seed, in agent-block order), not from torch's
    global one. The seeds of a group share :math:`\\sigma_k`: they take their agent steps
    in lockstep.
    """

    def __init__(
        self,
        spec: Bounded,
        sigma_init: float,
        decay_rate: float,
        sigma_min: float = 0.0,
        *,
        generators: Sequence[torch.Generator],
        action_key=ACTION_KEY,
    ) -> None:
        if not 0.0 <= decay_rate < 1.0:
            raise TD3ConfigError(f"td3.exploration.decay_rate must be in [0, 1), got {decay_rate}")
        if not 0.0 <= sigma_min <= sigma_init:
            raise TD3ConfigError(
                f"td3.exploration: need 0 <= sigma_min <= sigma ({sigma_min} vs {sigma_init})"
            )
        super().__init__(
            spec=spec,
            sigma_init=float(sigma_init),
            sigma_end=float(sigma_min),
            annealing_num_steps=1,
            action_key=action_key,
        )
        self.decay_rate = float(decay_rate)
        self.generators = list(generators)
        self._low = float(spec.space.low.min())
        self._high = float(spec.space.high.max())
        if not (
            torch.all(spec.space.low == self._low) and torch.all(spec.space.high == self._high)
        ):
            raise TD3ConfigError(
                "exploration noise needs the same bounds on every action component"
            )
        # float64: 50,000 float32 products drift ~1e-5 relative from (1-d)^n. The action
        # stays float32 (a 0-dim tensor does not promote it).
        self.register_buffer("sigma", self.sigma.double())

    def add_noise(self, action: torch.Tensor) -> torch.Tensor:
        """:math:`\\mathrm{clip}(a + \\sigma \\epsilon, -1, 1)` on a bare action tensor."""
        # The parent's law; the action box is [-1, 1]^3, so its projection is a clamp (the
        # generic spec projection first tests membership, which costs more than the actor
        # itself at batch size 1).
        epsilon = seedwise_standard_normal(action.shape, self.generators, action.dtype)
        noisy = action + self.sigma * epsilon
        return noisy.clamp_(self._low, self._high)

    def _add_noise(self, action: torch.Tensor) -> torch.Tensor:
        return self.add_noise(action)

    def step(self, frames: int = 1) -> None:
        """Apply ``n = frames`` agent steps of decay.

        :math:`\\sigma \\leftarrow \\max(\\sigma_{\\min}, \\sigma (1-d)^{n})`
        """
        # Python floats are IEEE doubles like the buffer: same values, no tensor op per step.
        sigma = max(
            float(self.sigma_end), float(self.sigma) * (1.0 - self.decay_rate) ** int(frames)
        )
        self.sigma.fill_(sigma)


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
    noise = DecayingGaussianNoise(
        spec,
        sigma_init=float(cfg["exploration"]["sigma"]),
        decay_rate=float(cfg["exploration"]["decay_rate"]),
        sigma_min=float(cfg["exploration"]["sigma_min"]),
        generators=[s.exploration for s in streams],
    )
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


def agent_group_specs(n_agents: int, obs_dim: int, action_dim: int) -> dict[str, Composite]:
    """Observation, action, reward and done specs of the ``("agents",)`` group (unbatched env).

    Returns a dict with keys ``observation``, ``action``, ``reward``, ``done`` (the
    latter holding ``done`` and ``terminated``), each a :class:`Composite` with an
    ``agents`` sub-composite of shape ``(n_agents,)``.
    """

    def group(**leaves):
        return Composite({AGENTS: Composite(leaves, shape=(n_agents,))})

    return {
        "observation": group(observation=Unbounded(shape=(n_agents, obs_dim), dtype=torch.float32)),
        "action": group(action=action_spec(n_agents, action_dim)),
        "reward": group(reward=Unbounded(shape=(n_agents, 1), dtype=torch.float32)),
        "done": group(
            done=Categorical(n=2, shape=(n_agents, 1), dtype=torch.bool),
            terminated=Categorical(n=2, shape=(n_agents, 1), dtype=torch.bool),
        ),
    }
