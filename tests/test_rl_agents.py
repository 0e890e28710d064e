"""TD3 agent group (TorchRL TD3Loss, SoftUpdate, exploration) on a toy env of the real specs;
one seed here (several seeds in one group: tests/test_rl_seed_group.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type

from sts_repro.rl.agents import build_td3
from sts_repro.rl.networks import (
    ACTION_KEY,
    OBSERVATION_KEY,
    AgentGroupMLP,
    TD3ConfigError,
    action_spec,
    agent_group_specs,
    agent_mlp_forward,
    agent_mlp_forward_numpy,
    make_agent_network,
    network_layers,
)
from sts_repro.rl.noise import DecayingGaussianNoise
from sts_repro.rl.replay import ArrayActor, SeedGroupReplay, random_transitions

from .conftest import compose_config

# Tests share 2 cores with other work: one torch thread avoids OpenMP spin-waits.
pytestmark = pytest.mark.usefixtures("one_torch_thread")


N, OBS, ACT = 3, 6, 3


@pytest.fixture()
def td3_cfg():
    return OmegaConf.to_container(compose_config("train").td3)


class ToyGainEnv(EnvBase):
    """Three agents, obs 6, action 3: x <- 0.9 x + 0.1 pad(action); reward -|x|^2 per agent."""

    def __init__(self, horizon: int = 10):
        super().__init__(device="cpu", batch_size=torch.Size([]))
        specs = agent_group_specs(N, OBS, ACT)
        self.observation_spec = specs["observation"]
        self.action_spec = specs["action"]
        self.reward_spec = specs["reward"]
        self.done_spec = specs["done"]
        self.horizon = horizon

    def _reset(self, td=None):
        self.t = 0
        self.x = torch.ones(N, OBS)
        return TensorDict(
            {
                "agents": TensorDict(
                    {
                        "observation": self.x.clone(),
                        "done": torch.zeros(N, 1, dtype=torch.bool),
                        "terminated": torch.zeros(N, 1, dtype=torch.bool),
                    },
                    [N],
                )
            },
            [],
        )

    def _step(self, td):
        a = td.get(ACTION_KEY)
        self.x = 0.9 * self.x + 0.1 * torch.cat([a, a], -1)
        self.t += 1
        done = torch.full((N, 1), self.t >= self.horizon)
        reward = -(self.x**2).sum(-1, keepdim=True)
        return TensorDict(
            {
                "agents": TensorDict(
                    {
                        "observation": self.x.clone(),
                        "reward": reward,
                        "done": done,
                        "terminated": done.clone(),
                    },
                    [N],
                )
            },
            [],
        )

    def _set_seed(self, seed):
        return None


def test_toy_env_has_the_group_specs_and_the_policy_acts_in_bounds(td3_cfg):
    env = ToyGainEnv()
    check_env_specs(env)
    torch.manual_seed(0)
    agents = build_td3(td3_cfg, [0], N, OBS, ACT)
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        rollout = env.rollout(10, agents.policy)
    action = rollout.get(ACTION_KEY)
    assert action.shape == (10, N, ACT)
    assert action.abs().max() <= 1.0
    assert rollout.get(("next", "agents", "reward")).shape == (10, N, 1)


@pytest.mark.parametrize("kind", ["agent_group_mlp", "multiagent_mlp"])
def test_agents_are_independent(kind):
    torch.manual_seed(0)
    net = make_agent_network(OBS, ACT, N, [16, 16], "relu", kind)
    x = torch.randn(5, N, OBS)
    y = net(x)
    x2 = x.clone()
    x2[:, 1] += 10.0  # perturb agent 1's input only
    y2 = net(x2)
    assert y.shape == (5, N, ACT)
    torch.testing.assert_close(y[:, [0, 2]], y2[:, [0, 2]])
    assert not torch.allclose(y[:, 1], y2[:, 1])
    # no parameter is shared: every weight has a leading agent dimension
    for w, b in network_layers(net):
        assert w.shape[0] == N and b.shape[0] == N


def test_agent_group_mlp_computes_what_multiagent_mlp_computes():
    torch.manual_seed(1)
    reference = make_agent_network(OBS + ACT, 1, N, [32, 32], "relu", "multiagent_mlp")
    ours = AgentGroupMLP(OBS + ACT, 1, N, [32, 32], "relu")
    with torch.no_grad():
        for (w, b), w_ours, b_ours in zip(
            network_layers(reference), ours.weights, ours.biases, strict=True
        ):
            w_ours.copy_(w)
            b_ours.copy_(b)
    obs, act = torch.randn(7, N, OBS), torch.rand(7, N, ACT)
    torch.testing.assert_close(ours(obs, act), reference(obs, act))


@pytest.mark.parametrize("activation", ["relu", "tanh", "elu"])
def test_numpy_forward_of_inference_agrees_with_the_torch_forward_of_training(activation):
    # Two implementations of one network (numpy for the 50 Hz evaluation, torch for
    # training): equal to float32 rounding, not bit for bit.
    torch.manual_seed(2)
    net = AgentGroupMLP(OBS, ACT, N, [128, 128], activation)
    with torch.no_grad():
        for b in net.biases:
            b.uniform_(-0.5, 0.5)
    layers = network_layers(net)
    obs = torch.randn(N, 64, OBS)
    with torch.no_grad():
        expected = agent_mlp_forward(layers, obs, activation)
        torch.testing.assert_close(net(obs.transpose(0, 1)), expected.transpose(0, 1))
    got = agent_mlp_forward_numpy(
        [(w.numpy(), b.numpy()) for w, b in layers], obs.numpy(), activation
    )
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, expected.numpy(), rtol=1e-5, atol=1e-6)


def test_actor_is_tanh_bounded_and_glorot_initialised(td3_cfg):
    torch.manual_seed(0)
    agents = build_td3(td3_cfg, [0], N, OBS, ACT)
    net = agents.actor.module[0]
    w0, b0 = network_layers(net)[0]
    assert torch.all(b0 == 0)
    bound = math.sqrt(6 / (OBS + 128))
    assert w0.abs().max() <= bound and w0.abs().max() > 0.9 * bound
    td = TensorDict({OBSERVATION_KEY: 1e3 * torch.randn(64, N, OBS)}, [64])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = agents.actor(td).get(ACTION_KEY)
    assert a.shape == (64, N, ACT) and a.abs().max() <= 1.0


def generators(seed=0):
    return [torch.Generator().manual_seed(seed)]


def test_exploration_std_decays_by_matlab_rule_and_actions_are_clipped():
    spec = action_spec(N, ACT)
    noise = DecayingGaussianNoise(spec, sigma_init=0.3, decay_rate=1e-5, generators=generators())
    for _ in range(1000):
        noise.step()
    assert float(noise.sigma) == pytest.approx(0.3 * (1 - 1e-5) ** 1000, rel=1e-5)
    noise.step(49_000)
    assert float(noise.sigma) == pytest.approx(0.3 * (1 - 1e-5) ** 50_000, rel=1e-4)
    floor = DecayingGaussianNoise(
        spec, sigma_init=0.3, decay_rate=0.5, sigma_min=0.1, generators=generators()
    )
    floor.step(10)
    assert float(floor.sigma) == pytest.approx(0.1)
    td = TensorDict({ACTION_KEY: torch.full((N, ACT), 0.99)}, [])
    with set_exploration_type(ExplorationType.RANDOM):
        noise = DecayingGaussianNoise(spec, sigma_init=0.3, decay_rate=0.0, generators=generators())
        out = noise(td.clone()).get(ACTION_KEY)
    assert out.max() <= 1.0 and not torch.allclose(out, td.get(ACTION_KEY))
    with pytest.raises(TD3ConfigError, match="decay_rate"):
        DecayingGaussianNoise(spec, sigma_init=0.3, decay_rate=1.5, generators=generators())


def _flat(params):
    return torch.cat([p.detach().flatten() for p in params.values(True, True)])


def test_update_delays_the_actor_and_soft_updates_targets(td3_cfg):
    torch.manual_seed(0)
    agents = build_td3({**td3_cfg, "batch_size": 32}, [0], N, OBS, ACT)
    batch = random_transitions(32, N, OBS, ACT)
    loss = agents.loss
    actor0 = _flat(loss.actor_network_params)
    critic0 = _flat(loss.qvalue_network_params)
    target_actor0 = _flat(loss.target_actor_network_params)
    target_critic0 = _flat(loss.target_qvalue_network_params)
    torch.testing.assert_close(actor0, target_actor0)

    loss_q, loss_a = agents.update(batch)  # 1st: critics only
    assert loss_a is None and loss_q.shape == (1,) and torch.isfinite(loss_q).all()
    torch.testing.assert_close(_flat(loss.actor_network_params), actor0)
    torch.testing.assert_close(_flat(loss.target_qvalue_network_params), target_critic0)
    assert not torch.allclose(_flat(loss.qvalue_network_params), critic0)

    critic1 = _flat(loss.qvalue_network_params)
    target_critic1 = _flat(loss.target_qvalue_network_params)
    loss_q, loss_a = agents.update(batch)  # 2nd: actor + targets too
    assert loss_a is not None and torch.isfinite(loss_a).all()
    actor2 = _flat(loss.actor_network_params)
    assert not torch.allclose(actor2, actor0)
    # Polyak: target <- target + tau (param - target), after this update's optimizer steps
    tau = td3_cfg["tau"]
    expected_actor = target_actor0 + tau * (actor2 - target_actor0)
    torch.testing.assert_close(_flat(loss.target_actor_network_params), expected_actor)
    critic2 = _flat(loss.qvalue_network_params)
    expected_critic = target_critic1 + tau * (critic2 - target_critic1)
    torch.testing.assert_close(_flat(loss.target_qvalue_network_params), expected_critic)
    assert not torch.allclose(critic2, critic1)


def test_td_target_uses_the_group_reward_and_terminated_keys(td3_cfg):
    torch.manual_seed(0)
    agents = build_td3(td3_cfg, [0], N, OBS, ACT)
    batch = random_transitions(16, N, OBS, ACT)
    terminated = torch.zeros(16, N, 1, dtype=torch.bool)
    terminated[:8] = True
    batch.set(("next", "agents", "terminated"), terminated)
    batch.set(("next", "agents", "done"), terminated.clone())
    _, meta = agents.loss.value_loss(batch)
    reward = batch.get(("next", "agents", "reward")).squeeze(-1)
    target, next_value = meta["target_value"], meta["next_state_value"]
    assert target.shape == (16, N)
    torch.testing.assert_close(target[:8], reward[:8])
    torch.testing.assert_close(target[8:], reward[8:] + td3_cfg["gamma"] * next_value[8:])


def test_updates_improve_the_toy_critic(td3_cfg):
    """The critic loss falls on a fixed buffer: the update wiring learns."""
    torch.manual_seed(0)
    agents = build_td3({**td3_cfg, "batch_size": 64}, [0], N, OBS, ACT)
    data = random_transitions(2000, N, OBS, ACT)
    # a learnable reward: r = -|obs|^2 per agent, non-terminal
    data.set(("next", "agents", "reward"), -(data.get(OBSERVATION_KEY) ** 2).sum(-1, keepdim=True))
    replay = SeedGroupReplay(2000, 1, N, OBS, ACT)
    replay.extend([data])
    sampling = [agents.streams[0].sampling]

    def critic_loss() -> float:
        batches = [replay.sample(64, sampling) for _ in range(5)]
        return float(np.mean([agents.loss.value_loss(b)[0].detach().item() for b in batches]))

    first = critic_loss()
    for _ in range(150):
        agents.update(replay.sample(64, sampling))
    last = critic_loss()
    assert last < 0.1 * first  # measured: 0.05 times (95.4 to 4.7)


def test_bad_td3_config_is_named(td3_cfg):
    with pytest.raises(TD3ConfigError, match="td3.network"):
        build_td3({**td3_cfg, "network": "transformer"}, [0], N, OBS, ACT)
    with pytest.raises(TD3ConfigError, match="td3.policy_delay"):
        build_td3({**td3_cfg, "policy_delay": 0}, [0], N, OBS, ACT)
    # A key TD3 does not have, or one taken away, the schema refuses naming it.
    for override in ("td3.gama=0.9", "~td3.gamma"):
        with pytest.raises(ConfigCompositionException, match="td3.gam"):
            compose_config("train", override)
    with pytest.raises(TD3ConfigError, match="at least one seed"):
        build_td3(td3_cfg, [], N, OBS, ACT)


def test_bench_update_reports_seed_groups_beside_separate_seeds_and_plain(td3_cfg):
    from sts_repro.bench.td3 import bench_update

    result = bench_update(
        {**td3_cfg, "batch_size": 16, "actor_hidden": [16, 16], "critic_hidden": [16, 16]},
        seed_counts=(2,),
        threads=(1,),
        n_updates=8,
        warmup=2,
        blocks=2,
        buffer_transitions=200,
    )
    variants = {(r["seeds"], r["variant"]) for r in result["results"]}
    assert variants == {
        (1, "torchrl/agent_group_mlp"),
        (1, "torchrl/multiagent_mlp"),
        (1, "plain"),
        (2, "torchrl/agent_group_mlp"),
        (2, "plain"),
    }
    assert all(r["ms_per_update"] > 0 and r["threads"] == 1 for r in result["results"])
    one, two = result["seed_groups"]
    assert (one["seeds"], two["seeds"]) == (1, 2)
    assert two["separate_processes_ms"] == pytest.approx(2 * one["ms_per_update"])
    assert two["ms_per_seed_update"] == pytest.approx(two["ms_per_update"] / 2)
    assert two["overhead_over_plain"] == pytest.approx(two["ms_per_update"] / two["plain_ms"])


def test_array_actor_of_the_training_loop_is_the_torchrl_policy(td3_cfg):
    torch.manual_seed(0)
    agents = build_td3(td3_cfg, [0], N, OBS, ACT)
    obs = torch.randn(N, OBS)
    exploration = agents.streams[0].exploration
    before = exploration.get_state()
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        expected = agents.policy(TensorDict({OBSERVATION_KEY: obs.clone()}, [])).get(ACTION_KEY)
    exploration.set_state(before)
    got = ArrayActor(agents, OBS)(obs.numpy()[None])
    np.testing.assert_array_equal(got[0], expected.numpy())


@pytest.mark.parametrize("critic", ["independent", "centralised"])
def test_both_critics_in_one_forward_compute_what_torchrl_computes(td3_cfg, critic):
    """The stacked critic function gives TD3Loss's own per-critic loop's losses and
    gradients (the loop is TorchRL's ``_vmap_qvalue_network00`` with deactivate_vmap)."""
    from torchrl.objectives import TD3Loss

    torch.manual_seed(0)
    agents = build_td3({**td3_cfg, "critic": critic}, [0, 1], N, OBS, ACT)
    loss = agents.loss
    assert loss._vmap_qvalue_network00 == loss._stacked_critics
    batch = random_transitions(64, 2 * N, OBS, ACT)

    def losses_and_grads():
        for s in agents.streams:  # the same smoothing noise for both runs
            s.smoothing.manual_seed(7)
        loss_q, meta = loss.value_loss(batch)
        loss_a, _ = loss.actor_loss(batch)
        params = [*loss.qvalue_network_params.values(True, True)]
        params += [*loss.actor_network_params.values(True, True)]
        grads = torch.autograd.grad((loss_q.sum() + loss_a.sum()), params)
        return loss_q, loss_a, meta["target_value"], grads

    stacked = losses_and_grads()
    TD3Loss._make_vmap(loss)  # TorchRL's own critic loop
    assert loss._vmap_qvalue_network00 != loss._stacked_critics
    looped = losses_and_grads()
    for a, b in zip(stacked[:3], looped[:3], strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    assert len(stacked[3]) == len(looped[3]) > 0
    for a, b in zip(stacked[3], looped[3], strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)
