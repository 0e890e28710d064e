"""The training's torch thread governor: it keeps the count whose timed block was faster,
follows a co-load that comes and goes, and switching counts leaves the training's numbers
bit for bit those of one thread throughout."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from sts_repro.rl import seed_group
from sts_repro.rl.checkpoint import TrainingError
from sts_repro.rl.thread_governor import ThreadGovernor
from sts_repro.rl.train_settings import TrainSettings
from sts_repro.rl.training import train

from .conftest import CONF_DIR

pytestmark = pytest.mark.usefixtures("one_torch_thread")


class FakeMachine:
    """A clock that advances, per agent step, by the step time of the thread count in use
    (``step_s[count]``, changed by a test to play a co-load that comes or goes)."""

    def __init__(self, step_s: dict[int, float]) -> None:
        self.step_s, self.now, self.threads, self.switches = dict(step_s), 0.0, None, []

    def clock(self) -> float:
        return self.now

    def set_threads(self, n: int) -> None:
        self.threads = n
        self.switches.append(n)

    def run(self, governor: ThreadGovernor, steps: int) -> None:
        for _ in range(steps):
            self.now += self.step_s[self.threads]
            governor.step()


def governor_on(machine: FakeMachine, counts=(1, 2)) -> ThreadGovernor:
    return ThreadGovernor(counts, machine.clock, machine.set_threads, every_steps=20, probe_steps=4)


def test_the_governor_keeps_the_faster_count_after_each_probe():
    idle = FakeMachine({1: 0.030, 2: 0.020})  # two threads faster, as on an idle machine
    governor = governor_on(idle)
    idle.run(governor, 10)
    assert governor.choices == [2] and idle.threads == 2
    idle.run(governor, 10)
    # probe: 4 steps at 1, 4 at 2; the rest of the period at 2
    assert governor.steps_at == {1: 4, 2: 16}

    busy = FakeMachine({1: 0.035, 2: 0.400})  # a busy core: two threads 11x slower
    governor = governor_on(busy)
    busy.run(governor, 10)
    assert governor.choices == [1] and busy.threads == 1 and governor.steps_at[2] == 4


def test_the_governor_follows_a_co_load_that_comes_and_goes():
    machine = FakeMachine({1: 0.030, 2: 0.020})
    governor = governor_on(machine)
    machine.run(governor, 20)
    machine.step_s[2] = 0.400  # a busy loop starts on one core
    machine.run(governor, 20)
    machine.step_s[2] = 0.020  # and stops
    machine.run(governor, 20)
    assert governor.choices == [2, 1, 2]
    # Each period: a block at the count in use, one at the other, the rest at the faster
    # (2, then 1, then 2): one switch per probe that changes the count, none to come back.
    assert machine.switches == [1, 2, 1, 2]


def test_a_count_within_the_margin_does_not_replace_the_one_in_use():
    machine = FakeMachine({1: 0.030, 2: 0.020})
    governor = governor_on(machine)
    machine.run(governor, 20)
    machine.step_s[1] = 0.019  # one thread 5 % faster: noise of a short block at idle
    machine.run(governor, 20)
    assert governor.choices == [2, 2] and governor.margin == pytest.approx(0.10)
    machine.step_s[1] = 0.017  # 15 % faster: beyond the margin
    machine.run(governor, 20)
    assert governor.choices == [2, 2, 1] and machine.threads == 1


def test_the_count_in_use_is_timed_before_any_switch():
    machine = FakeMachine({1: 0.030, 2: 0.020})
    governor = governor_on(machine)
    machine.run(governor, 20)
    assert machine.switches == [1, 2]  # the first probe starts at counts[0]
    machine.run(governor, 3)  # into the second probe's first block: still at 2
    assert machine.switches == [1, 2] and governor.current == 2
    machine.run(governor, 1)
    assert machine.switches == [1, 2, 1]


def test_a_slow_step_in_a_probe_does_not_decide_it():
    # An episode's end (reset, checkpoint) or the switch itself makes one step slow; the
    # block's median step ignores it where a mean would choose the other count.
    machine = FakeMachine({1: 0.030, 2: 0.020})
    governor = governor_on(machine)
    machine.run(governor, 4)  # into the block at two threads
    machine.now += 1.0
    machine.run(governor, 16)
    assert governor.choices == [2]


def test_one_count_is_set_once_and_never_probed():
    machine = FakeMachine({2: 0.5})
    governor = governor_on(machine, counts=(2,))
    machine.run(governor, 50)
    assert machine.switches == [2] and governor.choices == [] and governor.steps_at == {2: 50}


@pytest.mark.parametrize("threads", ["[]", "[0,2]", "[2,2]"])
def test_bad_thread_counts_are_refused(threads):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="train", overrides=[f"train.torch_threads={threads}"])
    with pytest.raises(TrainingError, match=r"train.torch_threads="):
        TrainSettings.from_config(cfg)


@pytest.fixture(scope="module")
def reference_path(tmp_path_factory):
    from sts_repro.stages.reference import run as reference_run

    out = tmp_path_factory.mktemp("governor_reference")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="reference", overrides=[f"paths.artifacts_dir={out}"])
    reference_run(cfg)
    return out / "reference" / "reference.npz"


def train_two_seeds(reference_path, out_dir, threads: str) -> dict:
    # The paper's network sizes (128-unit layers) and a 128-transition mini-batch: every
    # layer's product and the Adam steps are larger than torch's grain of 32,768
    # elements, so two threads really split them.
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(
            config_name="train",
            overrides=[
                f"paths.artifacts_dir={out_dir}",
                f"train.reference_path={reference_path}",
                f"train.out_dir={out_dir}",
                "train.seeds=[0,1]",
                f"train.torch_threads={threads}",
                "env.duration_s=0.4",  # 20 agent steps per episode
                "train.episodes=8",  # 160 agent steps, 33 updates
                "td3.batch_size=128",
                "td3.learning_starts=128",
                "logging.enabled=false",
            ],
        )
    return {t.seed: t for t in train(cfg, TrainSettings.from_config(cfg))}


def test_switching_thread_counts_trains_bit_for_bit_as_one_thread(
    reference_path, tmp_path, monkeypatch
):
    one = train_two_seeds(reference_path, tmp_path / "one", "[1]")
    two = train_two_seeds(reference_path, tmp_path / "two", "[2]")
    # A probe every 8 updating steps, 3 steps at each count: the count switches 8 times.
    monkeypatch.setattr(
        seed_group,
        "ThreadGovernor",
        functools.partial(ThreadGovernor, every_steps=8, probe_steps=3),
    )
    switching = train_two_seeds(reference_path, tmp_path / "switching", "[1,2]")
    assert two[0].steps_at_threads == {2: 33}
    assert switching[0].steps_at_threads[1] >= 12 and switching[0].steps_at_threads[2] >= 12
    assert torch.get_num_threads() in (1, 2)
    for seed in (0, 1):
        for other in (two, switching):
            a, b = one[seed].progress, other[seed].progress
            np.testing.assert_array_equal(a.episode_rewards, b.episode_rewards)
            np.testing.assert_array_equal(a.step_log.critic_loss, b.step_log.critic_loss)
            for key, value in one[seed].actor_state.items():
                assert torch.equal(other[seed].actor_state[key], value), (seed, key)
