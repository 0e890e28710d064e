"""What the training loop reads from the config: the ``train`` node and the ``td3`` values
of the loop itself (the agents read the rest, :mod:`sts_repro.rl.agents`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sts_repro.rl.checkpoint import TrainingError


@dataclass(frozen=True)
class TrainSettings:
    """The ``train`` config node.

    Attributes
    ----------
    seeds : the seeds trained together (``train.seeds``, by default the proposed
        controller's ``scheduler.seeds``).
    episodes : training episodes per seed (paper Table 7: 100).
    checkpoint_every : write ``checkpoint.pt`` every this many episodes of a seed.
    resume : continue from ``checkpoint.pt`` when it exists.
    average_window : episodes in the ``average_reward`` moving mean (MATLAB's
        ``ScoreAveragingWindowLength``, default 5).
    torch_threads : the torch thread counts the run chooses among while it trains, from
        the time of its own agent steps (:mod:`sts_repro.rl.thread_governor`); one count:
        that count throughout.
    out_dir : the checkpoint goes here, each seed's artifacts to ``seed_<k>/``.
    max_episode_steps : optional cap on agent steps per episode (``None``: the whole
        reference; 500 for 10 s).
    log_every_episodes : one log line per this many episodes of the whole run (all seeds
        together), and one after the last.
    """

    seeds: tuple[int, ...]
    episodes: int
    checkpoint_every: int
    resume: bool
    average_window: int
    torch_threads: tuple[int, ...]
    out_dir: Path
    max_episode_steps: int | None
    log_every_episodes: int

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> TrainSettings:
        """From the ``train`` node of ``conf/train.yaml``
        (:class:`sts_repro.config.TrainStageConfig`)."""
        node = cfg["train"]
        settings = cls(
            seeds=tuple(node["seeds"]),
            episodes=node["episodes"],
            checkpoint_every=node["checkpoint_every"],
            resume=node["resume"],
            average_window=node["average_window"],
            torch_threads=tuple(node["torch_threads"]),
            out_dir=Path(node["out_dir"]),
            max_episode_steps=node["max_episode_steps"],
            log_every_episodes=node["log_every_episodes"],
        )
        if not settings.seeds or len(set(settings.seeds)) != len(settings.seeds):
            raise TrainingError(f"train.seeds={list(settings.seeds)}: need distinct seeds")
        for name in (
            "episodes",
            "checkpoint_every",
            "average_window",
            "log_every_episodes",
        ):
            if getattr(settings, name) < 1:
                raise TrainingError(f"train.{name}={getattr(settings, name)} must be >= 1")
        threads = list(settings.torch_threads)
        if not threads or min(threads) < 1 or len(set(threads)) != len(threads):
            raise TrainingError(f"train.torch_threads={threads}: need distinct counts >= 1")
        return settings

    def seed_dir(self, seed: int) -> Path:
        """Where seed ``seed``'s artifacts go."""
        return self.out_dir / f"seed_{seed}"


@dataclass(frozen=True)
class UpdateSettings:
    """The ``td3`` values the loop itself reads (the agents read the rest)."""

    batch_size: int
    learning_starts: int
    updates_per_step: int
    buffer_size: int
    init_random_frames: int = 0

    @classmethod
    def from_config(cls, td3: Mapping[str, Any], max_steps: int) -> UpdateSettings:
        batch_size = int(td3["batch_size"])
        random_frames = int(td3.get("init_random_frames", 0))
        settings = cls(
            batch_size=batch_size,
            learning_starts=max(int(td3["learning_starts"]), batch_size, random_frames),
            updates_per_step=int(td3["updates_per_step"]),
            buffer_size=int(td3["buffer_size"]),
            init_random_frames=random_frames,
        )
        if settings.init_random_frames < 0:
            raise TrainingError(f"td3.init_random_frames={random_frames} must be >= 0")
        if settings.updates_per_step < 0:
            raise TrainingError(f"td3.updates_per_step={settings.updates_per_step} must be >= 0")
        if settings.buffer_size < max_steps:
            # A checkpoint taken mid-episode replays that episode's actions from storage.
            raise TrainingError(
                f"td3.buffer_size={settings.buffer_size} must hold an episode "
                f"({max_steps} agent steps)"
            )
        return settings
