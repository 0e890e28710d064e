"""Several seeds in one agent group: a seed's run does not depend on the seeds beside it,
and a run whose seeds are in different episodes resumes exactly after a kill."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from sts_repro.rl import training
from sts_repro.rl.agents import build_td3
from sts_repro.rl.env import SitToStandGainEnv
from sts_repro.rl.train_settings import TrainSettings
from sts_repro.rl.training import train
from sts_repro.stages.train import run

from .conftest import CONF_DIR, compose_config

# Tests share 2 cores with other work: one torch thread avoids OpenMP spin-waits.
pytestmark = pytest.mark.usefixtures("one_torch_thread")

# Seed 0 alone and among others agree to float32 rounding, not bit for bit: elementwise
# kernels (fused Adam, the Polyak lerp) take their vectorised loop or their scalar
# remainder depending on where an element sits in its tensor, and the two round
# differently; the critics' one-element output biases move by an ulp and the rest follows.
# Measured after 25 updates (1 or 2 torch threads): actor weights within 1.5e-8 (one
# float32 ulp at their size), losses within 2e-7 relative, rewards within 1e-7. A
# coupling between seeds (a gradient or an Adam statistic shared) would show at the scale
# of one Adam step, lr = 1e-3.
PARAM_ATOL = 1e-6
LOSS_RTOL = 1e-5


@pytest.fixture(scope="module")
def reference_path(tmp_path_factory):
    from sts_repro.stages.reference import run as reference_run

    out = tmp_path_factory.mktemp("seed_group_reference")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="reference", overrides=[f"paths.artifacts_dir={out}"])
    reference_run(cfg)
    return out / "reference" / "reference.npz"


def group_cfg(reference_path, out_dir, seeds, *overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(
            config_name="train",
            overrides=[
                f"paths.artifacts_dir={out_dir}",
                f"train.reference_path={reference_path}",
                f"train.out_dir={out_dir}",
                f"train.seeds={list(seeds)}",
                "train.torch_threads=[1]",
                "env.duration_s=0.4",  # 20 agent steps per episode
                "train.episodes=2",
                "td3.batch_size=16",
                "td3.learning_starts=16",
                "logging.enabled=false",
                *overrides,
            ],
        )


def trained(cfg) -> dict:
    return {t.seed: t for t in train(cfg, TrainSettings.from_config(cfg))}


def test_a_seeds_initial_weights_are_the_same_numbers_in_any_group():
    td3 = OmegaConf.to_container(compose_config("train").td3)
    alone = build_td3(td3, [0], 3, 6, 3)
    among = build_td3(td3, [2, 0, 1], 3, 6, 3)  # seed 0 is the second block
    for key, value in alone.actor_state_dict(0).items():
        assert torch.equal(value, among.actor_state_dict(1)[key]), key
    critics = alone.seed_state_dict(0)["params"]
    for key, value in among.seed_state_dict(1)["params"].items():
        assert torch.equal(value, critics[key]), key
    assert not torch.equal(
        alone.actor_state_dict(0)["module.0.weights.1"],
        among.actor_state_dict(0)["module.0.weights.1"],
    )


def test_a_seeds_trajectory_does_not_depend_on_the_seeds_beside_it(reference_path, tmp_path):
    alone = trained(group_cfg(reference_path, tmp_path / "alone", [0]))
    among = trained(group_cfg(reference_path, tmp_path / "among", [2, 0, 1]))
    a, b = alone[0], among[0]
    assert a.group == (0,) and b.group == (2, 0, 1)
    assert a.progress.n_updates == b.progress.n_updates == 40 - 16 + 1
    log_a, log_b = a.progress.step_log, b.progress.step_log
    for name in ("critic_loss", "actor_loss"):
        x, y = getattr(log_a, name), getattr(log_b, name)
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y))
        np.testing.assert_allclose(x, y, rtol=LOSS_RTOL, err_msg=name)
    np.testing.assert_allclose(log_a.reward, log_b.reward, rtol=LOSS_RTOL)
    for key, value in a.actor_state.items():
        torch.testing.assert_close(b.actor_state[key], value, rtol=0, atol=PARAM_ATOL)
    # The tolerance separates "the same run" from "another seed" by orders of magnitude.
    other = among[1].actor_state["module.0.weights.1"] - a.actor_state["module.0.weights.1"]
    assert other.abs().max() > 1e3 * PARAM_ATOL


UNEVEN = ("td3.exploration.sigma=1.0", "td3.batch_size=8")


@pytest.fixture()
def uneven_episodes(monkeypatch):
    """Episodes that end at different agent steps for different seeds, as the unsafe bound
    ends them: here when an action's first component exceeds 0.9 (with UNEVEN's wide
    exploration, about one step in five), which depends on the seed's own trajectory
    only. A checkpoint then finds some seeds in the middle of an episode."""
    real_step = SitToStandGainEnv.step_arrays

    def step(self, action):
        obs, reward, terminated = real_step(self, action)
        return obs, reward, terminated or float(action[0, 0]) > 0.9

    monkeypatch.setattr(SitToStandGainEnv, "step_arrays", step)


class Killed(Exception):
    pass


def test_a_kill_while_seeds_are_mid_episode_resumes_exactly(
    reference_path, tmp_path, monkeypatch, uneven_episodes
):
    seeds = [0, 1, 2]
    extra = (*UNEVEN, "train.episodes=4", "train.checkpoint_every=1")
    straight = run(group_cfg(reference_path, tmp_path / "straight", seeds, *extra))
    ends = {s: straight["seeds"][s]["summary"]["agent_steps"] for s in seeds}
    assert len(set(ends.values())) > 1, "the seeds' episodes should end at different steps"

    real_save = training.save_checkpoint
    saved = []

    def save_then_die(path, states):
        real_save(path, states)
        saved.append({s: int(st["progress"]["episode_steps"]) for s, st in states.items()})
        if len(saved) == 2:
            raise Killed

    monkeypatch.setattr(training, "save_checkpoint", save_then_die)
    killed_dir = tmp_path / "killed"
    with pytest.raises(Killed):
        run(group_cfg(reference_path, killed_dir, seeds, *extra))
    assert any(steps > 0 for steps in saved[-1].values()), saved  # a seed mid-episode
    monkeypatch.setattr(training, "save_checkpoint", real_save)

    resumed = run(group_cfg(reference_path, killed_dir, seeds, *extra))
    for seed in seeds:
        a, b = straight["seeds"][seed], resumed["seeds"][seed]
        assert a["summary"]["agent_steps"] == b["summary"]["agent_steps"]
        np.testing.assert_array_equal(a["curve"].to_numpy(), b["curve"].to_numpy())
        pa = torch.load(a["outputs"]["policy"], weights_only=True)
        pb = torch.load(b["outputs"]["policy"], weights_only=True)
        for key in pa:
            assert torch.equal(pa[key], pb[key]), (seed, key)


def test_seeds_resumed_at_different_steps_train_as_separate_groups(
    reference_path, tmp_path, uneven_episodes
):
    seeds = [0, 1, 2]
    out = tmp_path / "run"
    first = trained(group_cfg(reference_path, out, seeds, *UNEVEN))
    steps = {s: first[s].progress.agent_steps for s in seeds}
    assert len(set(steps.values())) > 1
    more = trained(group_cfg(reference_path, out, seeds, *UNEVEN, "train.episodes=3"))
    straight = trained(
        group_cfg(reference_path, tmp_path / "straight", seeds, *UNEVEN, "train.episodes=3")
    )
    for seed in seeds:
        assert more[seed].progress.episodes_done == 3
        assert len(more[seed].group) < len(seeds)  # its own group: the others are elsewhere
        assert more[seed].progress.agent_steps == straight[seed].progress.agent_steps
        for key, value in straight[seed].actor_state.items():
            torch.testing.assert_close(more[seed].actor_state[key], value, rtol=0, atol=PARAM_ATOL)
