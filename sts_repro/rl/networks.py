"""The agents' networks: per-agent MLPs of an agent group, their layers, the group's keys
and specs.

Each joint type (hip, knee, ankle) has its own agent: an actor :math:`\\mu_{\\theta_j}` and
two critics :math:`Q_{\\varphi_{j,1}}, Q_{\\varphi_{j,2}}`, none of their parameters shared
with the other agents (paper, Section 3.4: "three independent agents"). TorchRL holds the
agents in one ``("agents",)`` group so that a single :class:`~torchrl.objectives.TD3Loss`
call updates all of them with batched matrix products; the agent dimension is a batch
dimension of every weight, so the agents stay mathematically independent:

.. math::

    h^{(j)}_{l+1} = \\sigma\\big(h^{(j)}_l W^{(j)}_l + b^{(j)}_l\\big), \\qquad
    \\mu_{\\theta_j}(s) = \\tanh\\big(h^{(j)}_L W^{(j)}_L + b^{(j)}_L\\big) \\in [-1, 1]^3 .

Keys (TorchRL's multi-agent convention): ``("agents", "observation")`` ``(*B, n, 6)``,
``("agents", "action")`` ``(*B, n, 3)``, ``("agents", "reward" | "done" | "terminated")``
``(*B, n, 1)``, ``("agents", "state_action_value")`` ``(*B, n, 1)``, ``n = 3K`` for ``K``
seeds (:mod:`sts_repro.rl.agent_group`).

Choices where the paper is silent (``conf/td3``): hidden activation ReLU (MATLAB's
default TD3 networks use ``reluLayer``; the paper only states the tanh output),
Glorot-uniform weights and zero biases (the defaults of MATLAB's ``fullyConnectedLayer``).
The actor and critic factories are :mod:`sts_repro.rl.agents`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.modules import MultiAgentMLP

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
