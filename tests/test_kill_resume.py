"""`kill -9` during training of the default seeds (one process, one agent group), then a
rerun: the rerun trains only the episodes after the last checkpoint, and every seed's
artifacts end as an uninterrupted run's, bit for bit.

The kill comes from the trainer itself, right after its second checkpoint
(``STS_REPRO_KILL_AT_CHECKPOINT``, :mod:`sts_repro.rl.training`): no polling, no race."""

import os
import re
import signal
import subprocess
import sys

import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_dir

from sts_repro.rl.training import KILL_AT_CHECKPOINT_ENV

from .conftest import CONF_DIR, ROOT

EPISODES = 4
KILL_AT_CHECKPOINT = 2  # with checkpoint_every=1: after episode 2 of the lockstep seeds
SEEDS = (0, 1, 2, 3, 4)  # conf/controller/proposed.yaml
EPISODE_LINE = re.compile(r"\[train seed (\d+)\] episode +(\d+)/(\d+)")


def train_command(artifacts, out_dir):
    return [
        sys.executable,
        "-m",
        "pipelines.train",
        f"paths.artifacts_dir={artifacts}",
        f"train.out_dir={out_dir}",
        "env.duration_s=0.4",  # 20 agent steps per episode
        f"train.episodes={EPISODES}",
        "train.checkpoint_every=1",
        "td3.batch_size=8",
        "td3.learning_starts=8",
        "train.torch_threads=[1]",  # the 2 cores are shared with other work
        "logging.enabled=false",
        "hydra.verbose=sts_repro.rl.seed_group",  # its per-seed episode lines, at DEBUG
    ]


def episodes_trained(output: str) -> dict[int, list[int]]:
    """``{seed: [episode, ...]}`` from the trainer's per-episode log lines."""
    trained = {}
    for seed, episode, total in EPISODE_LINE.findall(output):
        assert int(total) == EPISODES
        trained.setdefault(int(seed), []).append(int(episode))
    return trained


@pytest.mark.slow
def test_kill_during_training_then_rerun(tmp_path):
    from sts_repro.stages.reference import run as reference_run

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        reference_run(
            compose(config_name="reference", overrides=[f"paths.artifacts_dir={tmp_path}"])
        )
    killed_dir = tmp_path / "training" / "killed"
    env = {**os.environ, KILL_AT_CHECKPOINT_ENV: str(KILL_AT_CHECKPOINT)}
    killed = subprocess.run(
        train_command(tmp_path, killed_dir),
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    seeds = torch.load(killed_dir / "checkpoint.pt", weights_only=True)["seeds"]
    assert sorted(seeds) == list(SEEDS)
    at_kill = {s: int(seeds[s]["progress"]["episodes_done"]) for s in SEEDS}
    # Killed after its 2nd checkpoint: some episodes done, not all (with lockstep
    # episodes of equal length, 2 each; a seed's early end moves the checkpoints).
    assert max(at_kill.values()) >= 1 and max(at_kill.values()) < EPISODES, at_kill
    before = episodes_trained(killed.stdout + killed.stderr)
    assert not any((killed_dir / f"seed_{s}" / "training_curve.csv").exists() for s in SEEDS)

    resumed = subprocess.run(
        train_command(tmp_path, killed_dir), cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    # The rerun trains the episodes after each seed's checkpoint, and only those.
    after = episodes_trained(resumed.stdout + resumed.stderr)
    for seed in SEEDS:
        assert before.get(seed, []) == list(range(1, at_kill[seed] + 1)), before
        assert after[seed] == list(range(at_kill[seed] + 1, EPISODES + 1)), after
    straight_dir = tmp_path / "training" / "straight"
    straight = subprocess.run(
        train_command(tmp_path, straight_dir),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert straight.returncode == 0, straight.stderr[-2000:]
    # The control: the uninterrupted run logs every episode of every seed once.
    whole = episodes_trained(straight.stdout + straight.stderr)
    assert whole == {s: list(range(1, EPISODES + 1)) for s in SEEDS}
    assert sorted(p.name for p in killed_dir.iterdir()) == sorted(
        p.name for p in straight_dir.iterdir()
    )
    for seed in SEEDS:
        killed, straight = killed_dir / f"seed_{seed}", straight_dir / f"seed_{seed}"
        assert sorted(p.name for p in killed.iterdir()) == sorted(
            p.name for p in straight.iterdir()
        )
        pd.testing.assert_frame_equal(
            pd.read_csv(killed / "training_curve.csv"), pd.read_csv(straight / "training_curve.csv")
        )
        a = torch.load(killed / "policy.pt", weights_only=True)
        b = torch.load(straight / "policy.pt", weights_only=True)
        assert all(torch.equal(a[k], b[k]) for k in a), seed
