"""The ``td3`` group (``conf/td3/paper.yaml``): the gain scheduler's agents."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class TD3ExplorationConfig:
    sigma: float
    decay_rate: float
    sigma_min: float


@dataclass
class TD3Config:
    """The ``td3`` group: the gain scheduler's agents and their training (Table 7)."""

    network: str
    actor_hidden: list[int]
    critic_hidden: list[int]
    activation: str
    num_critics: int
    gamma: float
    tau: float
    batch_size: int
    actor_lr: float
    critic_lr: float
    loss_function: str
    policy_delay: int
    target_policy_noise: float
    target_noise_clip: float
    exploration: TD3ExplorationConfig
    buffer_size: int
    learning_starts: int
    updates_per_step: int
    deactivate_vmap: bool
    init_random_frames: int = 0  # agent steps of uniform random actions before learning
    critic: str = "independent"  # independent | centralised (each critic sees its seed's actions)
