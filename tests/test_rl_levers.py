"""The TD3 levers (config values, the paper's setting the default): the reward's e2 with
the nominal k1, normalised weights and the reward shares they produce, the uniform
warm-up before learning."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from sts_repro.rl.agents import build_td3, make_critic
from sts_repro.rl.checkpoint import TrainingError
from sts_repro.rl.env import (
    EnvConfigError,
    GainEnvSettings,
    episode_reward_shares,
    make_gain_env,
    reward_terms,
    tracking_signals,
)
from sts_repro.rl.networks import TD3ConfigError
from sts_repro.rl.replay import random_transitions
from sts_repro.rl.seeds import SeedStreams
from sts_repro.rl.train_settings import UpdateSettings
from sts_repro.rl.training import uniform_actions

from .test_rl_env import artifacts, train_cfg  # noqa: F401  (the module fixture)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _task_obs(e1_deg, de1_deg_s):
    """A planted task observation: both legs with the same errors, reference at 0."""
    e1, de1 = np.deg2rad(np.asarray(e1_deg)), np.deg2rad(np.asarray(de1_deg_s))
    return {
        "joint_angles": np.tile(e1, (2, 1)),
        "reference_angles": np.zeros((2, 3)),
        "joint_velocities": np.tile(de1, (2, 1)),
        "reference_velocities": np.zeros((2, 3)),
        "torque": np.full((2, 3), 10.0),
        "phase_fraction": np.array([0.5]),
    }


def test_the_reward_e2_uses_the_k1_asked_for():
    k1_in_force = np.array([100.0, 50.0, 20.0])
    k1_nominal = np.array([230.0, 150.0, 50.0])
    s = tracking_signals(_task_obs([0.1, 0.2, -0.1], [1.0, 0.0, 2.0]), k1_in_force)
    e1, de1 = np.array([0.1, 0.2, -0.1]), np.array([1.0, 0.0, 2.0])
    in_force = reward_terms(s)
    nominal = reward_terms(s, k1_nominal)
    np.testing.assert_allclose(in_force[0], e1**2)
    np.testing.assert_allclose(in_force[1], (de1 + k1_in_force * e1) ** 2)
    np.testing.assert_allclose(nominal[1], (de1 + k1_nominal * e1) ** 2)
    np.testing.assert_allclose(nominal[2], 100.0)


def test_bad_lever_values_are_refused_with_the_key():
    base = dict(control_timestep_s=0.02, unsafe_error_deg=30, w_p=1, w_v=1, w_tau=1)
    scale = (1.0,) * 6
    with pytest.raises(EnvConfigError, match="env.reward.e2_k1"):
        GainEnvSettings(**base, obs_scale=scale, e2_k1="target")
    with pytest.raises(EnvConfigError, match="env.reward.weights"):
        GainEnvSettings(**base, obs_scale=scale, weights="equal")
    with pytest.raises(EnvConfigError, match="env.reward.tracking_share"):
        GainEnvSettings(**base, obs_scale=scale, tracking_share=1.0)


def test_normalised_weights_give_the_stated_shares_at_the_nominal_gains(artifacts):  # noqa: F811
    env = make_gain_env(
        train_cfg(artifacts, "env.reward.weights=normalised", "env.reward.tracking_share=0.8")
    )
    shares = episode_reward_shares(env, lambda obs: np.zeros((3, 3)))
    expected = np.array([0.8, 0.1, 0.1])[:, None]
    np.testing.assert_allclose(shares, np.broadcast_to(expected, (3, 3)), rtol=1e-9)
    # Another schedule (every scale at 1.5) moves the shares: they are measured.
    moved = episode_reward_shares(env, lambda obs: np.ones((3, 3)))
    np.testing.assert_allclose(moved.sum(axis=0), 1.0)
    assert not np.allclose(moved, expected)


def test_fixed_weights_shares_are_the_weighted_terms(artifacts):  # noqa: F811
    env = make_gain_env(train_cfg(artifacts))
    np.testing.assert_allclose(env.reward_weights[:, 0], [1.0, 1e-4, 1e-5])
    shares = episode_reward_shares(env, lambda obs: np.zeros((3, 3)))
    np.testing.assert_allclose(shares.sum(axis=0), 1.0)
    assert np.all(shares > 0)


def test_uniform_warm_up_actions_are_per_seed_and_reproducible():
    a = uniform_actions([SeedStreams.from_seed(0), SeedStreams.from_seed(1)], 3, 3)
    b = uniform_actions([SeedStreams.from_seed(0), SeedStreams.from_seed(1)], 3, 3)
    assert a.shape == (2, 3, 3) and a.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(a) <= 1.0) and not np.array_equal(a[0], a[1])
    many = uniform_actions([SeedStreams.from_seed(3)] * 1, 300, 3)
    assert many.min() < -0.9 and many.max() > 0.9  # spread over [-1, 1]


def test_learning_waits_for_the_warm_up():
    td3 = {"batch_size": 256, "learning_starts": 256, "updates_per_step": 1, "buffer_size": 1000}
    assert UpdateSettings.from_config(td3, 500).learning_starts == 256
    warm = UpdateSettings.from_config({**td3, "init_random_frames": 600}, 500)
    assert warm.learning_starts == 600 and warm.init_random_frames == 600
    with pytest.raises(TrainingError, match="init_random_frames"):
        UpdateSettings.from_config({**td3, "init_random_frames": -1}, 500)


# -- the centralised critic ------------------------------------------------------------


def test_a_centralised_critic_sees_its_seeds_actions_and_no_other_seeds():
    torch.manual_seed(0)
    critic = make_critic(6, 6, 3, [16], critic="centralised", agents_per_seed=3)  # 2 seeds
    obs, action = torch.randn(4, 6, 6), torch.randn(4, 6, 3)

    def q(a):
        td = TensorDict({("agents", "observation"): obs, ("agents", "action"): a}, [4])
        return critic(td).get(("agents", "state_action_value"))

    base = q(action)
    moved = action.clone()
    moved[:, 2] += 1.0  # seed 0's ankle agent
    changed = (q(moved) - base).abs().amax(dim=(0, 2))
    assert torch.all(changed[:3] > 0)  # every agent of seed 0 sees it
    assert torch.all(changed[3:] == 0)  # seed 1 does not
    independent = make_critic(6, 6, 3, [16])
    td = TensorDict({("agents", "observation"): obs, ("agents", "action"): moved}, [4])
    td0 = TensorDict({("agents", "observation"): obs, ("agents", "action"): action}, [4])
    diff = (
        (
            independent(td).get(("agents", "state_action_value"))
            - independent(td0).get(("agents", "state_action_value"))
        )
        .abs()
        .amax(dim=(0, 2))
    )
    assert torch.all(diff[[0, 1, 3, 4, 5]] == 0) and diff[2] > 0  # only its own action
    with pytest.raises(TD3ConfigError, match="td3.critic"):
        make_critic(3, 6, 3, [16], critic="shared")


def test_a_centralised_td3_group_updates(artifacts):  # noqa: F811
    td3 = OmegaConf.to_container(train_cfg(artifacts, "td3.critic=centralised").td3)
    agents = build_td3({**td3, "batch_size": 16}, [0, 1], 3, 6, 3)
    batch = random_transitions(16, 6, 6, 3)
    for _ in range(2):
        loss_q, loss_a = agents.update(batch)
    assert loss_q.shape == (2,) and torch.isfinite(loss_q).all() and torch.isfinite(loss_a).all()
