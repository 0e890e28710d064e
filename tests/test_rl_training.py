"""TD3 training runs on 0.4 s episodes: artifacts, checkpoint/resume, determinism, policy files
(one seed here; several seeds in one group: tests/test_rl_seed_group.py)."""

from __future__ import annotations

import json
import logging
import re
import shutil

import numpy as np
import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from sts_repro.rl.agents import make_actor
from sts_repro.rl.checkpoint import TrainingError
from sts_repro.rl.policy import (
    PolicyFileError,
    expected_actor_shapes,
    load_actor_state,
    load_gain_scheduler,
    load_policy,
    read_policy_meta,
)
from sts_repro.stages.train import run

from .conftest import CONF_DIR

# Tests share 2 cores with other work: one torch thread avoids OpenMP spin-waits.
pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def reference_path(tmp_path_factory):
    from sts_repro.stages.reference import run as reference_run

    out = tmp_path_factory.mktemp("rl_train_reference")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="reference", overrides=[f"paths.artifacts_dir={out}"])
    reference_run(cfg)
    return out / "reference" / "reference.npz"


def tiny_cfg(reference_path, out_dir, *overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(
            config_name="train",
            overrides=[
                f"paths.artifacts_dir={out_dir.parent}",
                f"train.reference_path={reference_path}",
                f"train.out_dir={out_dir}",
                "train.seeds=[0]",
                "train.torch_threads=[1]",
                "env.duration_s=0.4",  # 20 agent steps per episode
                "train.episodes=2",
                "train.checkpoint_every=1",
                "td3.batch_size=8",
                "td3.learning_starts=8",
                "logging.enabled=false",
                *overrides,
            ],
        )


@pytest.fixture(scope="module")
def first_run(reference_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("train")
    result = run(tiny_cfg(reference_path, out))
    return out, result


def curve_of(result, seed=0) -> pd.DataFrame:
    return result["seeds"][seed]["curve"]


def summary_of(result, seed=0) -> dict:
    return result["seeds"][seed]["summary"]


def rewards_of(curve: pd.DataFrame) -> np.ndarray:
    return curve.pivot(index="episode", columns="joint", values="reward")[
        ["hip", "knee", "ankle"]
    ].to_numpy()


def test_tiny_run_writes_policy_curve_figure_and_checkpoint(first_run):
    root, result = first_run
    out = root / "seed_0"
    for name in ("policy.pt", "policy.json", "training_curve.csv", "fig14_training.png"):
        assert (out / name).stat().st_size > 0, name
    curve = pd.read_csv(out / "training_curve.csv")
    assert list(curve.columns) == ["episode", "joint", "reward", "average_reward"]
    assert len(curve) == 2 * 3 and set(curve["joint"]) == {"hip", "knee", "ankle"}
    hip = curve[curve["joint"] == "hip"]
    assert hip["average_reward"].iloc[1] == pytest.approx(hip["reward"].mean())
    assert summary_of(result)["agent_steps"] == 40
    assert summary_of(result)["updates"] == 40 - 8 + 1
    ckpt = torch.load(root / "checkpoint.pt", weights_only=True)
    assert list(ckpt["seeds"]) == [0]
    assert ckpt["seeds"][0]["progress"]["episodes_done"] == 2
    state = torch.load(out / "policy.pt", weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    summary = json.loads((out / "training_summary.json").read_text())
    assert summary["agent_steps"] == 40 and summary["ms_per_update"] > 0
    assert summary["group"] == [0] and summary["cpu_time_s"] > 0
    assert (
        0
        < summary["cpu_utilisation"]
        == pytest.approx(summary["cpu_time_s"] / summary["wall_time_s"])
    )


def test_rerun_resumes_from_the_checkpoint_and_matches_an_uninterrupted_run(
    first_run, reference_path, tmp_path, caplog
):
    # Resumed in a copy: the module's first run stays the 2-episode run other tests read.
    out = tmp_path / "resumed"
    shutil.copytree(first_run[0], out)
    first = first_run[1]
    caplog.set_level(logging.INFO, logger="sts_repro")
    resumed = run(tiny_cfg(reference_path, out, "train.episodes=3"))
    assert "resumed" in caplog.text
    assert summary_of(resumed)["agent_steps"] == 60
    np.testing.assert_array_equal(rewards_of(curve_of(resumed))[:2], rewards_of(curve_of(first)))

    straight = run(tiny_cfg(reference_path, tmp_path / "straight", "train.episodes=3"))
    # same seed: same first-episode rewards; resumed: the same run as without the kill
    np.testing.assert_array_equal(rewards_of(curve_of(straight)), rewards_of(curve_of(resumed)))
    a = torch.load(out / "seed_0" / "policy.pt", weights_only=True)
    b = torch.load(tmp_path / "straight" / "seed_0" / "policy.pt", weights_only=True)
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)


def test_the_log_gets_one_line_per_n_episodes_of_all_seeds_and_one_after_the_last(
    reference_path, tmp_path, caplog
):
    # 2 seeds x 3 episodes = 6 episodes, a line every 4: after episode 4 and after 6.
    caplog.set_level(logging.INFO, logger="sts_repro")
    overrides = ("train.seeds=[0,1]", "train.episodes=3", "train.log_every_episodes=4")
    run(tiny_cfg(reference_path, tmp_path, *overrides))
    info = [r.getMessage() for r in caplog.records if r.levelno >= logging.INFO]
    lines = [m for m in info if m.startswith("[train] ")]
    assert [line.split()[2] for line in lines] == ["4/6", "6/6"], lines
    assert "of the last 4:" in lines[0] and "of the last 2:" in lines[1], lines
    # The per-seed episode lines are DEBUG only.
    assert not [m for m in info if re.match(r"\[train seed \d+\] episode", m)], info


def test_another_seed_explores_differently_and_is_recorded_to_rerun(
    first_run, reference_path, tmp_path
):
    from sts_repro.logging.recording import entity_components

    _, first = first_run
    other = run(
        tiny_cfg(
            reference_path,
            tmp_path,
            "train.seeds=[1]",
            "train.episodes=1",
            "logging.enabled=true",
            f"paths.rerun_dir={tmp_path}",
        )
    )
    assert not np.array_equal(rewards_of(curve_of(other, 1))[0], rewards_of(curve_of(first))[0])
    contents = entity_components(tmp_path / "train_seed_1.rrd")
    assert contents["/train/step/reward/hip"]["Scalars:scalars"] == 20
    assert contents["/train/episode/return/ankle"]["Scalars:scalars"] == 1
    assert contents["/train/step/gain_scale/knee/Kr"]["Scalars:scalars"] == 20


def test_checkpoint_of_another_config_or_code_is_not_resumed(
    reference_path, tmp_path, caplog, monkeypatch
):
    # A finished 2-episode checkpoint: resumed, it would add no step; not resumed, the run
    # trains both episodes again and replaces it.
    from sts_repro.rl import checkpoint

    caplog.set_level(logging.INFO, logger="sts_repro")
    out = tmp_path
    first = run(tiny_cfg(reference_path, out))
    caplog.clear()
    resumed = run(tiny_cfg(reference_path, out))
    assert "resumed" in caplog.text
    assert summary_of(resumed)["updates"] == summary_of(first)["updates"]

    caplog.clear()
    monkeypatch.setattr(checkpoint, "source_digest", lambda: "other code")
    afresh = run(tiny_cfg(reference_path, out))
    assert "written for another config or code" in caplog.text
    assert summary_of(afresh)["agent_steps"] == 40
    np.testing.assert_array_equal(rewards_of(curve_of(afresh)), rewards_of(curve_of(first)))

    monkeypatch.undo()
    caplog.clear()
    other_config = run(tiny_cfg(reference_path, out, "td3.tau=0.01"))
    assert "starting afresh" in caplog.text
    assert summary_of(other_config)["agent_steps"] == 40
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert ckpt["seeds"][0]["progress"]["episodes_done"] == 2
    with pytest.raises(TrainingError, match="seed 0 has 2 episodes, more than train.episodes=1"):
        run(tiny_cfg(reference_path, out, "td3.tau=0.01", "train.episodes=1"))


def test_trained_policy_loads_and_schedules_like_the_actor(first_run, reference_path):
    root, _ = first_run
    out = root / "seed_0"
    policy, meta = load_policy(out / "policy.pt")
    actor = make_actor(3, 6, 3, meta["actor_hidden"], meta["activation"], meta["network"])
    actor.load_state_dict(torch.load(out / "policy.pt", weights_only=True))
    obs = np.random.default_rng(0).normal(size=(3, 6)).astype(np.float32)
    with torch.no_grad():
        expected = actor(TensorDict({("agents", "observation"): torch.from_numpy(obs)}, []))
    np.testing.assert_allclose(
        policy.act(obs), expected.get(("agents", "action")).numpy(), atol=1e-6
    )

    scheduler = load_gain_scheduler({"policy_path": str(root / "seed_{seed}" / "policy.pt")}, 0)

    class Ctrl:
        k1 = np.array([230.0, 150.0, 50.0])

    task_obs = {
        "joint_angles": np.full((2, 3), 0.3),
        "joint_velocities": np.zeros((2, 3)),
        "reference_angles": np.full(3, 0.29),
        "reference_velocities": np.zeros(3),
        "torque": np.full((2, 3), 50.0),
        "phase_fraction": np.array([0.5]),
    }
    action = scheduler(task_obs, Ctrl())
    assert action.shape == (3, 3) and np.abs(action).max() <= 1.0


@pytest.fixture()
def expected(first_run):
    root, _ = first_run
    return expected_actor_shapes(read_policy_meta(root / "seed_0" / "policy.json"))


def test_policy_file_that_is_not_the_expected_state_dict_is_refused(first_run, expected, tmp_path):
    root, _ = first_run
    good = torch.load(root / "seed_0" / "policy.pt", weights_only=True)
    key = next(iter(good))

    def write(name, obj):
        path = tmp_path / name
        torch.save(obj, path)
        return path

    with pytest.raises(PolicyFileError, match="policy file not found"):
        load_actor_state(tmp_path / "missing.pt", expected)
    with pytest.raises(PolicyFileError, match="expected an actor state dict, got a list"):
        load_actor_state(write("list.pt", [1, 2]), expected)
    wrong = dict(good)
    wrong[key] = torch.zeros(2, 2)
    with pytest.raises(PolicyFileError, match=rf"wrong.pt: '{key}' has shape \(2, 2\), expected"):
        load_actor_state(write("wrong.pt", wrong), expected)
    missing = {k: v for k, v in good.items() if k != key}
    with pytest.raises(PolicyFileError, match=f"missing actor parameter '{key}'"):
        load_actor_state(write("short.pt", missing), expected)
    with pytest.raises(PolicyFileError, match="unexpected key 'extra'"):
        load_actor_state(write("extra.pt", {**good, "extra": torch.zeros(1)}), expected)
    with pytest.raises(PolicyFileError, match="not a weights-only loadable state dict"):
        load_actor_state(write("object.pt", {"x": object()}), expected)
    (tmp_path / "garbage.pt").write_bytes(b"not a torch file")
    with pytest.raises(PolicyFileError, match="garbage.pt: not a weights-only loadable"):
        load_actor_state(tmp_path / "garbage.pt", expected)
    nan = dict(good)
    nan[key] = torch.full_like(good[key], float("nan"))
    with pytest.raises(PolicyFileError, match="non-finite"):
        load_actor_state(write("nan.pt", nan), expected)


def test_train_config_trains_the_proposed_controllers_seeds_in_one_process():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="train", return_hydra_config=True)
        evaluate = compose(config_name="evaluate")
        five = compose(
            config_name="train", overrides=["controllers.proposed.scheduler.seeds=[0,1,2]"]
        )
    # One seed list: the one the evaluation loads policies for.
    assert (
        list(cfg.train.seeds)
        == list(evaluate.controllers.proposed.scheduler.seeds)
        == [
            0,
            1,
            2,
            3,
            4,
        ]
    )
    assert list(five.train.seeds) == [0, 1, 2]
    assert cfg.hydra.sweeper.params is None  # no multirun over seeds: one process
    assert "joblib" in cfg.hydra.launcher._target_.lower()  # still there for grids of configs
    assert list(cfg.train.torch_threads) == [1, 2]
    assert cfg.train.episodes == 100 and cfg.td3.batch_size == 256


def test_evaluation_schedules_gains_exactly_as_the_training_env(first_run, reference_path):
    """The proposed controller's rollout (evaluation code path) chooses, step by step, the
    actions the deterministic actor chooses in the training env: one observation law."""
    from sts_repro.reference.io import load_reference
    from sts_repro.rl.env import make_gain_env
    from sts_repro.runs.controller import run_controller

    root, _ = first_run
    out = root / "seed_0"
    template = str(root / "seed_{seed}" / "policy.pt")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(
            config_name="evaluate",
            overrides=[
                "controller=proposed",
                f"controller.scheduler.policy_path='{template}'",
                "controller.scheduler.seeds=[0]",
                f"evaluation.reference_path={reference_path}",
                "evaluation.duration_s=0.4",
            ],
        )
    reference = load_reference(reference_path).head(0.4)
    (rollout,) = run_controller(cfg, cfg.controller, reference)
    assert rollout.controller == "proposed" and rollout.seed == 0 and not rollout.diverged
    scales = rollout.gain_scale[1::20]  # the scale chosen at each agent step

    env = make_gain_env(tiny_cfg(reference_path, root))
    policy, _ = load_policy(out / "policy.pt")
    obs, expected, terminated = env.reset_arrays(), [], False
    while not terminated:
        action = policy.act(obs)
        expected.append(1.0 + 0.5 * action)
        obs, _, terminated = env.step_arrays(action)
    np.testing.assert_allclose(scales, np.stack(expected), rtol=1e-6, atol=1e-7)
    assert np.ptp(scales) > 0  # the policy does change the gains


def test_the_stage_leaves_denormals_on_for_the_calling_thread(first_run):
    """The train stage flushes float32 denormals while it trains (a speed fix) and unsets
    the flag for the calling thread afterwards, so the process's other float arithmetic
    (hypothesis, numpy) keeps IEEE gradual underflow."""
    tiny = np.float32(np.finfo(np.float32).smallest_subnormal)
    assert tiny * np.float32(1.0) > 0
    assert torch.tensor([1e-40]).mul(1.0).item() > 0
