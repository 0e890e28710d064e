"""TorchRL environment of the TD3 gain scheduler: the dm-control ``SitToStand`` task with
the RBF-MFAC controller inside (paper Sec. 3.4).

Every agent step (``control_timestep_s`` = 0.02 s, 20 physics ticks at 1 kHz) the three
agents (hip, knee, ankle) each choose :math:`u = [u_{k_1}, u_{k_2}, u_{K_r}] \\in [-1, 1]^3`;
the controller runs the next 20 ticks with the gains of that joint type scaled on both
legs (Eqs. 27-29):

.. math:: k_1 = (1 + 0.5 u_{k_1}) k_{01}, \\quad k_2 = (1 + 0.5 u_{k_2}) k_{02}, \\quad
          K_r = (1 + 0.5 u_{K_r}) k_{03} .

Agent ``j`` observes (Eq. 25), at the end of the step,

.. math:: s_j = \\big[e_1, e_2, q, q_d, \\tau_{t-1}, \\rho\\big] \\oslash c, \\qquad
          e_1 = q - q_d, \\quad e_2 = \\dot e_1 + k_1 e_1, \\quad \\rho = t / T

with ``q``, ``e1`` in degrees, ``e2`` in deg/s, ``tau`` the torque applied over the last
tick in Nm, and ``c`` fixed per-component scales (config ``env.obs_scale``; the paper
gives none, they only make every component O(1) for the networks). ``k1`` is the gain
in force (the previous action's). The two legs get the same gains and track the same
reference, so an agent sees the **mean of the two legs** of each joint signal: both
legs matter to the gains it sets, and neither is privileged.

Its reward (Eq. 30), with the same units and each square averaged over the two legs:

.. math:: r_j = -\\big(w_p \\overline{e_1^2} + w_v \\overline{e_2^2}
          + w_\\tau \\overline{\\tau^2}\\big)

Two levers, config values, the paper's setting first (the paper defines ``e2`` with
``k1`` but does not say which ``k1`` its reward uses, nor its weights):

- ``env.reward.e2_k1``: ``in_force`` (the ``k1`` the agent itself scales, as in the
  observation) or ``nominal`` (Table 5's ``k1``: lowering ``k1`` then no longer lowers
  the cost without better tracking). The observation's ``e2`` keeps the ``k1`` in force.
- ``env.reward.weights``: ``fixed`` (``w_p, w_v, w_tau`` as configured, one value for
  every joint) or ``normalised``: per joint ``j`` and term ``i`` with mean per-step value
  :math:`\\bar c_{ij}` over one episode at the nominal gains (every action 0),
  :math:`w_{ij} = s_i / \\bar c_{ij}` with shares ``s = (tracking_share, (1 -
  tracking_share) / 2, (1 - tracking_share) / 2)``: at the nominal gains the tracking
  term then carries ``tracking_share`` of every agent's cost (1/3: equal shares; e.g.
  0.8: tracking-dominant) and the nominal per-step cost is 1.

:func:`episode_reward_shares` measures each term's share of an episode's cost.

The episode ends after ``T`` (the reference's duration, 10 s: 500 steps) or when any
joint's tracking error exceeds ``unsafe_error_deg`` (checked by the closed loop every
10 ms). Both set ``terminated``: ``rho`` is part of the state, so the end of the rise is
a true terminal state of the finite-horizon task, not a truncation.

Keys: ``("agents", "observation")`` (3, 6), ``("agents", "action")`` (3, 3),
``("agents", "reward" | "done" | "terminated")`` (3, 1), and the same ``done`` /
``terminated`` at the root, shaped (1,), for TorchRL's reset logic.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite
from torchrl.envs import EnvBase

from sts_repro.controllers import build_controller
from sts_repro.joints import JOINTS
from sts_repro.reference.io import load_reference
from sts_repro.rl.networks import AGENTS, agent_group_specs
from sts_repro.task import SitToStand, SitToStandPhysics, make_environment

OBSERVATION_NAMES: tuple[str, ...] = (
    "e1_deg",
    "e2_deg_s",
    "q_deg",
    "q_d_deg",
    "tau_prev_nm",
    "rho",
)
"""Components of an agent's observation (Eq. 25), in order; the keys of ``env.obs_scale``."""
GAIN_NAMES: tuple[str, str, str] = ("k1", "k2", "k_r")
REWARD_TERMS: tuple[str, str, str] = ("tracking_e1", "velocity_e2", "torque")
"""The three terms of Eq. 30, in order."""
E2_K1_CHOICES: tuple[str, ...] = ("in_force", "nominal")
WEIGHT_RULES: tuple[str, ...] = ("fixed", "normalised")
N_AGENTS = len(JOINTS)
OBS_DIM = len(OBSERVATION_NAMES)
ACTION_DIM = len(GAIN_NAMES)
_RAD2DEG = 180.0 / np.pi


class EnvConfigError(ValueError):
    """An ``env`` config value is missing or invalid."""


@dataclass(frozen=True)
class GainEnvSettings:
    """What the RL environment adds to the task (config node ``env``; its values live in
    ``conf/train.yaml`` and ``conf/episode/default.yaml``).

    Attributes
    ----------
    control_timestep_s : agent step, s (paper Table 7 "sample time").
    unsafe_error_deg : tracking error that ends an episode as unsafe, deg.
    w_p : weight of ``e1^2``, 1/deg^2 (``weights: fixed``).
    w_v : weight of ``e2^2``, 1/(deg/s)^2 (``weights: fixed``).
    w_tau : weight of ``tau^2``, 1/Nm^2 (``weights: fixed``).
    obs_scale : (6,) divisors of the observation components, in
        :data:`OBSERVATION_NAMES` order and units.
    e2_k1 : the ``k1`` of the reward's ``e2``: ``in_force`` or ``nominal``.
    weights : ``fixed`` or ``normalised`` (module docstring).
    tracking_share : the tracking term's share at the nominal gains (``normalised``).
    """

    control_timestep_s: float
    unsafe_error_deg: float
    w_p: float
    w_v: float
    w_tau: float
    obs_scale: tuple[float, ...]
    e2_k1: str = "in_force"
    weights: str = "fixed"
    tracking_share: float = 1.0 / 3.0

    def __post_init__(self) -> None:
        if not self.control_timestep_s > 0:
            raise EnvConfigError(f"env.control_timestep_s={self.control_timestep_s} must be > 0")
        if not self.unsafe_error_deg > 0:
            raise EnvConfigError(f"env.unsafe_error_deg={self.unsafe_error_deg} must be > 0")
        for name in ("w_p", "w_v", "w_tau"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise EnvConfigError(f"env.reward.{name}={value} must be a finite number >= 0")
        if len(self.obs_scale) != OBS_DIM or not all(
            np.isfinite(s) and s > 0 for s in self.obs_scale
        ):
            raise EnvConfigError(f"env.obs_scale: expected 6 positive scales, got {self.obs_scale}")
        if self.e2_k1 not in E2_K1_CHOICES:
            raise EnvConfigError(
                f"env.reward.e2_k1={self.e2_k1!r}: expected one of {', '.join(E2_K1_CHOICES)}"
            )
        if self.weights not in WEIGHT_RULES:
            raise EnvConfigError(
                f"env.reward.weights={self.weights!r}: expected one of {', '.join(WEIGHT_RULES)}"
            )
        if not 0 < self.tracking_share < 1:
            raise EnvConfigError(
                f"env.reward.tracking_share={self.tracking_share}: must be in (0, 1)"
            )

    @classmethod
    def from_config(cls, node: Mapping[str, Any]) -> GainEnvSettings:
        """From the ``env`` node of ``conf/train.yaml`` (:class:`sts_repro.config.EnvConfig`)."""
        reward = node["reward"]
        return cls(
            control_timestep_s=node["control_timestep_s"],
            unsafe_error_deg=node["unsafe_error_deg"],
            w_p=reward["w_p"],
            w_v=reward["w_v"],
            w_tau=reward["w_tau"],
            obs_scale=tuple(node["obs_scale"][n] for n in OBSERVATION_NAMES),
            e2_k1=reward.get("e2_k1", "in_force"),
            weights=reward.get("weights", "fixed"),
            tracking_share=reward.get("tracking_share", 1.0 / 3.0),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "control_timestep_s": self.control_timestep_s,
            "unsafe_error_deg": self.unsafe_error_deg,
            "reward": {
                "w_p": self.w_p,
                "w_v": self.w_v,
                "w_tau": self.w_tau,
                "e2_k1": self.e2_k1,
                "weights": self.weights,
                "tracking_share": self.tracking_share,
            },
            "obs_scale": dict(zip(OBSERVATION_NAMES, self.obs_scale, strict=True)),
        }


def tracking_signals(task_obs: Mapping[str, np.ndarray], k1: np.ndarray) -> dict[str, np.ndarray]:
    """Per-leg signals of the observation and reward from the task's observation.

    Parameters
    ----------
    task_obs : :meth:`SitToStand.get_observation` (rad, rad/s, Nm).
    k1 : (3,) backstepping gain in force, 1/s.

    Returns
    -------
    dict of ``(2, 3)`` arrays ``e1_deg``, ``e2_deg_s``, ``q_deg``, ``tau_nm`` and
    ``(3,)`` ``q_d_deg``, plus ``rho`` (float).
    """
    q = task_obs["joint_angles"]
    e1 = (q - task_obs["reference_angles"]) * _RAD2DEG
    de1 = (task_obs["joint_velocities"] - task_obs["reference_velocities"]) * _RAD2DEG
    return {
        "e1_deg": e1,
        "de1_deg_s": de1,
        "e2_deg_s": de1 + k1 * e1,
        "q_deg": q * _RAD2DEG,
        "q_d_deg": task_obs["reference_angles"] * _RAD2DEG,
        "tau_nm": task_obs["torque"],
        "rho": float(task_obs["phase_fraction"][0]),
    }


def _observation_from(s: Mapping[str, Any], obs_scale: np.ndarray, out: np.ndarray) -> np.ndarray:
    # Leg means as (right + left) / 2: np.mean's Python wrapper costs more than the maths.
    out[:, 0] = 0.5 * (s["e1_deg"][0] + s["e1_deg"][1])
    out[:, 1] = 0.5 * (s["e2_deg_s"][0] + s["e2_deg_s"][1])
    out[:, 2] = 0.5 * (s["q_deg"][0] + s["q_deg"][1])
    out[:, 3] = s["q_d_deg"]
    out[:, 4] = 0.5 * (s["tau_nm"][0] + s["tau_nm"][1])
    out[:, 5] = s["rho"]
    out /= obs_scale
    return out


def _reward_from(s: Mapping[str, Any], w_p, w_v, w_tau, k1_reward=None) -> np.ndarray:
    # The weights are numbers or (3,) per-joint arrays; k1_reward None: the e2 in force.
    e1, tau = s["e1_deg"], s["tau_nm"]
    e2 = s["e2_deg_s"] if k1_reward is None else s["de1_deg_s"] + k1_reward * e1
    cost = w_p * (e1[0] ** 2 + e1[1] ** 2) + w_v * (e2[0] ** 2 + e2[1] ** 2)
    cost += w_tau * (tau[0] ** 2 + tau[1] ** 2)
    return -0.5 * cost


def reward_terms(s: Mapping[str, Any], k1_reward=None) -> np.ndarray:
    """``(3 terms, 3 joints)`` unweighted leg-mean squares of Eq. 30: ``e1^2`` (deg^2),
    ``e2^2`` ((deg/s)^2, with ``k1_reward`` or, if None, the k1 in force), ``tau^2``
    (Nm^2), in :data:`REWARD_TERMS` order."""
    e1, tau = s["e1_deg"], s["tau_nm"]
    e2 = s["e2_deg_s"] if k1_reward is None else s["de1_deg_s"] + k1_reward * e1
    return np.stack([np.mean(e1**2, axis=0), np.mean(e2**2, axis=0), np.mean(tau**2, axis=0)])


def agent_observation(
    task_obs: Mapping[str, np.ndarray],
    k1: np.ndarray,
    obs_scale: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The agents' ``(3, 6)`` float32 observation (Eq. 25, leg means, divided by ``obs_scale``)."""
    out = np.empty((N_AGENTS, OBS_DIM), dtype=np.float32) if out is None else out
    return _observation_from(tracking_signals(task_obs, k1), np.asarray(obs_scale), out)


def agent_reward(
    task_obs: Mapping[str, np.ndarray], k1: np.ndarray, w_p: float, w_v: float, w_tau: float
) -> np.ndarray:
    """``(3,)`` rewards of Eq. 30, squares averaged over the two legs.

    :math:`r_j = -(w_p \\overline{e_1^2} + w_v \\overline{e_2^2} + w_\\tau \\overline{\\tau^2})`
    """
    return _reward_from(tracking_signals(task_obs, k1), w_p, w_v, w_tau)


class SitToStandGainEnv(EnvBase):
    """TorchRL env around the dm-control ``SitToStand`` environment, one agent per joint type.

    Parameters
    ----------
    physics : the plant.
    controller : an RBF-MFAC controller (anything with ``set_gain_scale`` and ``k1``).
    reference : the trajectory, sampled at the physics rate; its duration is ``T``.
    settings : reward weights, observation scales, agent step, unsafe bound.

    Besides TorchRL's ``reset``/``step``, :meth:`reset_arrays` and :meth:`step_arrays`
    run the same episode on numpy arrays (what the training loop uses: no TensorDict
    per agent step); ``_reset``/``_step`` are thin wrappers around them.
    """

    batch_locked = True

    def __init__(
        self,
        physics: SitToStandPhysics,
        controller: Any,
        reference: Any,
        settings: GainEnvSettings,
    ) -> None:
        super().__init__(device="cpu", batch_size=torch.Size([]))
        if not hasattr(controller, "set_gain_scale") or not hasattr(controller, "k1"):
            raise EnvConfigError(
                f"controller {getattr(controller, 'name', controller)!r} has no gain schedule "
                "(set_gain_scale, k1): the TD3 env needs an RBF-MFAC controller"
            )
        self.settings = settings
        self.physics = physics
        self.controller = controller
        self.reference = reference
        self.task = SitToStand(
            reference,
            controller,
            disturbance=None,
            error_bound_rad=np.deg2rad(self.settings.unsafe_error_deg),
            record=False,
        )
        self.dm_env = make_environment(physics, self.task, self.settings.control_timestep_s)
        self.ticks_per_step = round(self.settings.control_timestep_s / physics.timestep())
        self.max_steps = int(np.ceil((len(reference) - 1) / self.ticks_per_step))
        self._obs_scale = np.asarray(self.settings.obs_scale, dtype=np.float32)
        self._obs = np.zeros((N_AGENTS, OBS_DIM), dtype=np.float32)
        self.steps = 0
        self._k1_reward = None
        if settings.e2_k1 == "nominal":
            self._k1_reward = np.asarray(controller.k1_nominal, dtype=float).copy()
        self._w = (self.settings.w_p, self.settings.w_v, self.settings.w_tau)
        if settings.weights == "normalised":
            self._w = tuple(self._normalised_weights())

        specs = agent_group_specs(N_AGENTS, OBS_DIM, ACTION_DIM)
        self.observation_spec = specs["observation"]
        self.action_spec = specs["action"]
        self.reward_spec = specs["reward"]
        done = specs["done"]
        done.set("done", Categorical(n=2, shape=(1,), dtype=torch.bool))
        done.set("terminated", Categorical(n=2, shape=(1,), dtype=torch.bool))
        self.done_spec = done

    # -- numpy path ----------------------------------------------------------------------
    def reset_arrays(self, episode: int = 0) -> np.ndarray:
        """Start an episode from the seated keyframe; returns the ``(3, 6)`` observation.
        ``episode`` (the training seed's episode index) does not matter here: every episode
        on one plant starts alike (:class:`~sts_repro.rl.randomize.SubjectSampledGainEnv`
        draws its subject from it)."""
        time_step = self.dm_env.reset()
        self.steps = 0
        signals = tracking_signals(time_step.observation, self.controller.k1)
        return _observation_from(signals, self._obs_scale, self._obs).copy()

    def step_arrays(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """One agent step with ``action`` ``(3, 3)`` in [-1, 1].

        Returns ``(observation (3, 6) float32, reward (3,) float32, terminated)``.
        """
        time_step = self.dm_env.step(
            np.asarray(action, dtype=np.float64).reshape(N_AGENTS, ACTION_DIM)
        )
        self.steps += 1
        signals = tracking_signals(time_step.observation, self.controller.k1)
        obs = _observation_from(signals, self._obs_scale, self._obs).copy()
        reward = _reward_from(signals, *self._w, self._k1_reward).astype(np.float32)
        self._signals = signals
        return obs, reward, bool(time_step.last())

    @property
    def reward_weights(self) -> np.ndarray:
        """``(3 terms, 3 joints)`` weights in force (:data:`REWARD_TERMS` order)."""
        return np.stack([np.broadcast_to(np.asarray(w, dtype=float), (N_AGENTS,)) for w in self._w])

    def last_reward_terms(self) -> np.ndarray:
        """``(3 terms, 3 joints)`` unweighted terms of the last step's reward."""
        return reward_terms(self._signals, self._k1_reward)

    def _normalised_weights(self) -> np.ndarray:
        """Weights of ``weights: normalised`` from one episode at the nominal gains."""
        self._w = (1.0, 1.0, 1.0)
        mean = episode_reward_terms(self, lambda obs: np.zeros((N_AGENTS, ACTION_DIM)))
        mean = mean / max(self.steps, 1)
        share = self.settings.tracking_share
        shares = np.array([share, 0.5 * (1 - share), 0.5 * (1 - share)])[:, None]
        if not np.all(np.isfinite(mean) & (mean > 0)):
            raise EnvConfigError(
                "env.reward.weights=normalised: a reward term is zero over the nominal episode"
            )
        return shares / mean

    @property
    def unsafe(self) -> bool:
        """Whether the last episode ended on the unsafe-tracking bound (or divergence)."""
        loop = self.task.closed_loop
        return bool(loop is not None and loop.diverged)

    # -- TorchRL -------------------------------------------------------------------------
    def _flags(self, terminated: bool) -> dict:
        flag = torch.tensor([terminated])
        group = flag.expand(N_AGENTS, 1).clone()
        return {
            "done": flag,
            "terminated": flag.clone(),
            AGENTS: {"done": group, "terminated": group.clone()},
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        obs = torch.from_numpy(self.reset_arrays())
        out = TensorDict(
            {AGENTS: TensorDict({"observation": obs}, batch_size=[N_AGENTS])}, batch_size=[]
        )
        out.update(self._flags(False))
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((AGENTS, "action")).detach().cpu().numpy()
        obs, reward, terminated = self.step_arrays(action)
        out = TensorDict(
            {
                AGENTS: TensorDict(
                    {
                        "observation": torch.from_numpy(obs),
                        "reward": torch.from_numpy(reward).unsqueeze(-1),
                    },
                    batch_size=[N_AGENTS],
                )
            },
            batch_size=[],
        )
        out.update(self._flags(terminated))
        return out

    def _set_seed(self, seed: int | None) -> None:
        # The episode is deterministic (keyframe start, controller reset, warm-start
        # cleared); the randomness of training lives in the agents' noise.
        return None


def episode_reward_terms(env: SitToStandGainEnv, act) -> np.ndarray:
    """``(3 terms, 3 joints)`` sums over one episode of the unweighted reward terms
    (:func:`reward_terms`), acting with ``act`` (``(3, 6)`` observation -> ``(3, 3)``
    action)."""
    obs = env.reset_arrays()
    total = np.zeros((len(REWARD_TERMS), N_AGENTS))
    done = False
    while not done and env.steps < env.max_steps:
        obs, _, done = env.step_arrays(act(obs))
        total += env.last_reward_terms()
    return total


def episode_reward_shares(env: SitToStandGainEnv, act) -> np.ndarray:
    """``(3 terms, 3 joints)`` share of each weighted term in each agent's cost over one
    episode acted by ``act``: :math:`w_{ij} \\sum_t c_{ij}(t) / \\sum_i w_{ij} \\sum_t
    c_{ij}(t)`; each column sums to 1."""
    weighted = env.reward_weights * episode_reward_terms(env, act)
    return weighted / weighted.sum(axis=0, keepdims=True)


def make_gain_env(cfg: Mapping[str, Any]) -> SitToStandGainEnv:
    """Build the env from a composed ``train`` config (``plant``, ``controller``, ``env``,
    ``train.reference_path``; ``env.duration_s`` truncates the reference, e.g. for tests)."""
    path = Path(str(cfg["train"]["reference_path"]))
    if not path.exists():
        raise EnvConfigError(f"{path}: reference artifact not found (run `make reference`)")
    reference = load_reference(path)
    try:
        reference = reference.head(cfg["env"]["duration_s"])
    except ValueError as err:
        raise EnvConfigError(f"env.{err}") from None
    return gain_env_on(cfg, cfg["plant"], reference, GainEnvSettings.from_config(cfg["env"]))


def gain_env_on(
    cfg: Mapping[str, Any],
    plant_cfg: Mapping[str, Any],
    reference: Any,
    settings: GainEnvSettings,
) -> SitToStandGainEnv:
    """The env on ``plant_cfg`` seated at ``reference``'s start, with ``cfg``'s controller
    and closed-loop models."""
    physics = SitToStandPhysics.from_config(plant_cfg, reference.seated_posture_deg(), cfg)
    controller = build_controller(cfg["controller"], physics)
    return SitToStandGainEnv(physics, controller, reference, settings)


__all__ = [
    "ACTION_DIM",
    "GAIN_NAMES",
    "N_AGENTS",
    "OBSERVATION_NAMES",
    "OBS_DIM",
    "Composite",
    "EnvConfigError",
    "GainEnvSettings",
    "SitToStandGainEnv",
    "agent_observation",
    "agent_reward",
    "episode_reward_shares",
    "episode_reward_terms",
    "gain_env_on",
    "make_gain_env",
    "reward_terms",
    "tracking_signals",
]
