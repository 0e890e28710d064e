"""Domain randomisation over a subject population (`train.randomize=population`,
sts_repro/rl/randomize.py): which subject an episode runs on, that it runs on that
subject's plant and reference, resume, and the config's errors."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from sts_repro.rl.checkpoint import TrainingError, config_fingerprint
from sts_repro.rl.randomize import SubjectSampledGainEnv, subject_for_episode
from sts_repro.stages.train import population_subjects, run

from .conftest import compose_config
from .test_rl_training import reference_path  # noqa: F401 - the module's fixture

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def population_cfg(reference_path, out_dir, *overrides):  # noqa: F811
    return compose_config(
        "train_population",
        f"paths.artifacts_dir={out_dir.parent}",
        f"train.reference_path={reference_path}",
        f"train.out_dir={out_dir}",
        "controllers.proposed_population.scheduler.seeds=[0]",
        "train.population.size=3",
        "train.torch_threads=[1]",
        "env.duration_s=0.2",  # 10 agent steps per episode
        "train.episodes=4",
        "train.checkpoint_every=2",
        "td3.batch_size=8",
        "td3.learning_starts=8",
        "logging.enabled=false",
        *overrides,
    )


def test_the_subject_of_an_episode_depends_on_the_seeds_and_the_episode_only():
    draws = [subject_for_episode(2027, 0, e, 3) for e in range(300)]
    assert draws == [subject_for_episode(2027, 0, e, 3) for e in range(300)]
    assert set(draws) == {0, 1, 2}
    # each about a third of 300 (binomial sd 8.2: 5 sd either side)
    assert all(59 <= draws.count(i) <= 141 for i in range(3))
    assert draws != [subject_for_episode(2027, 1, e, 3) for e in range(300)]
    assert draws != [subject_for_episode(2026, 0, e, 3) for e in range(300)]
    assert subject_for_episode(2027, 0, 5, 1) == 0


class _FakeEnv:
    def __init__(self, name, max_steps=10):
        self.name, self.max_steps, self.steps, self.unsafe = name, max_steps, 0, False

    def reset_arrays(self):
        return np.full((3, 6), self.name, dtype=np.float32)

    def step_arrays(self, action):
        return np.full((3, 6), self.name, dtype=np.float32), np.zeros(3), False


def test_the_sampled_env_runs_the_episode_on_its_subject():
    envs = [_FakeEnv(i) for i in range(4)]
    env = SubjectSampledGainEnv(envs, seed=3, population_seed=7)
    for episode in range(20):
        subject = subject_for_episode(7, 3, episode, 4)
        assert env.reset_arrays(episode)[0, 0] == subject
        assert env.step_arrays(np.zeros((3, 3)))[0][0, 0] == subject
        assert env.current is envs[subject]
    assert env.max_steps == 10
    with pytest.raises(ValueError, match=r"\[10, 12\] agent steps"):
        SubjectSampledGainEnv([_FakeEnv(0), _FakeEnv(1, max_steps=12)], 0, 0)
    with pytest.raises(ValueError, match="at least one"):
        SubjectSampledGainEnv([], 0, 0)


def test_each_subject_has_its_own_plant_and_reference(reference_path, tmp_path):  # noqa: F811
    cfg = population_cfg(reference_path, tmp_path / "t")
    subjects = population_subjects(cfg)
    assert len(subjects) == 3
    masses = [plant["subject"]["mass_kg"] for plant, _ in subjects]
    heights = [plant["subject"]["height_m"] for plant, _ in subjects]
    assert len(set(masses)) == 3 and len(set(heights)) == 3
    # A subject's reference is built on its own body: the taller, the later its hips
    # differ; at least the three seated postures are not all the same.
    seated = [tuple(np.round(ref.q[0], 6)) for _, ref in subjects]
    assert len(set(seated)) > 1
    assert all(len(ref) == len(subjects[0][1]) for _, ref in subjects)
    # The nominal train config has no subjects.
    assert population_subjects(compose_config("train")) is None


def test_bad_randomize_values_are_refused_with_the_key(reference_path, tmp_path):  # noqa: F811
    cfg = population_cfg(reference_path, tmp_path / "t", "train.randomize=everything")
    with pytest.raises(TrainingError, match=r"train.randomize='everything': expected one of"):
        population_subjects(cfg)
    cfg = population_cfg(reference_path, tmp_path / "t")
    cfg.reference = None
    with pytest.raises(TrainingError, match="needs a `reference` config"):
        population_subjects(cfg)
    cfg = population_cfg(reference_path, tmp_path / "t", "train.population.size=0")
    with pytest.raises(ValueError, match=r"train.population.size: must be at least 1"):
        population_subjects(cfg)


def test_the_population_is_part_of_the_checkpoint_fingerprint(reference_path, tmp_path):  # noqa: F811
    base = population_cfg(reference_path, tmp_path / "t")
    key = config_fingerprint(base, 0)
    assert key == config_fingerprint(population_cfg(reference_path, tmp_path / "t"), 0)
    for override in (
        "train.population.seed=1",
        "train.population.size=4",
        "reference.synthetic.timing.seat_off=0.4",
        "train.randomize=none",
    ):
        changed = population_cfg(reference_path, tmp_path / "t", override)
        assert config_fingerprint(changed, 0) != key, override


def test_a_randomised_run_resumes_exactly_and_differs_from_the_nominal_one(
    reference_path,  # noqa: F811
    tmp_path,
):
    straight = run(population_cfg(reference_path, tmp_path / "straight"))
    out = tmp_path / "resumed"
    run(population_cfg(reference_path, out, "train.episodes=2"))
    resumed = run(population_cfg(reference_path, out))
    curve = pd.read_csv(tmp_path / "straight" / "seed_0" / "training_curve.csv")
    again = pd.read_csv(out / "seed_0" / "training_curve.csv")
    np.testing.assert_array_equal(curve["reward"], again["reward"])
    assert resumed["seeds"][0]["summary"]["agent_steps"] == 40
    a = torch.load(out / "seed_0" / "policy.pt", weights_only=True)
    b = torch.load(tmp_path / "straight" / "seed_0" / "policy.pt", weights_only=True)
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=0, atol=0)
    # The same training on the nominal subject only sees other episodes.
    nominal = run(population_cfg(reference_path, tmp_path / "nominal", "train.randomize=none"))
    assert not np.array_equal(
        nominal["seeds"][0]["curve"]["reward"].to_numpy(), curve["reward"].to_numpy()
    )
    assert straight["seeds"][0]["summary"]["episodes"] == 4
