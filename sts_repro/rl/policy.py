"""A trained TD3 gain scheduler at evaluation time: load, validate, act at 50 Hz.

``policy.pt`` is the actor group's state dict (written by
:func:`sts_repro.rl.checkpoint.save_policy`), loaded with ``torch.load(weights_only=True)``
and checked key by key and shape by shape against the actor that ``policy.json``
describes before any value is used. Inference then runs in numpy: the deterministic
actor of each agent (no exploration noise),

.. math:: u_j = \\tanh\\big(\\cdots \\sigma(s_j W^{(j)}_1 + b^{(j)}_1) \\cdots W^{(j)}_L
          + b^{(j)}_L\\big),

through :func:`sts_repro.rl.networks.agent_mlp_forward_numpy`, about 20 microseconds per
call for three 6-128-128-3 agents.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numba
import numpy as np
import torch
from omegaconf import OmegaConf

from sts_repro.rl.agents import make_actor
from sts_repro.rl.env import _RAD2DEG, ACTION_DIM, N_AGENTS, OBS_DIM, OBSERVATION_NAMES
from sts_repro.rl.networks import agent_mlp_forward_numpy, network_layers

POLICY_FORMAT = "sts_repro.td3_gain_scheduler/1"

logger = logging.getLogger(__name__)


class PolicyFileError(ValueError):
    """A policy file is missing, unreadable or not the actor state dict expected."""


def read_policy_meta(path: str | Path) -> dict[str, Any]:
    """``policy.json`` beside a ``policy.pt``: network kind, sizes, obs scales."""
    path = Path(path)
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise PolicyFileError(
            f"{path}: policy description not found (written by `make train`)"
        ) from None
    except json.JSONDecodeError as err:
        raise PolicyFileError(f"{path}: not valid JSON ({err.msg}, line {err.lineno})") from None
    if not isinstance(meta, dict) or meta.get("format") != POLICY_FORMAT:
        raise PolicyFileError(f"{path}: not a {POLICY_FORMAT} policy description")
    for key in ("network", "actor_hidden", "activation", "env"):
        if key not in meta:
            raise PolicyFileError(f"{path}: missing key {key!r}")
    return meta


def actor_from_meta(meta: Mapping[str, Any]):
    """A freshly initialised actor of the architecture ``meta`` (``policy.json``) describes."""
    return make_actor(
        N_AGENTS,
        OBS_DIM,
        ACTION_DIM,
        list(meta["actor_hidden"]),
        str(meta["activation"]),
        str(meta["network"]),
    )


def expected_actor_shapes(meta: Mapping[str, Any]) -> dict[str, torch.Size]:
    """Key -> shape of the actor state dict that ``meta`` describes."""
    return {k: v.shape for k, v in actor_from_meta(meta).state_dict().items()}


def load_actor_state(
    path: str | Path, expected: Mapping[str, torch.Size]
) -> dict[str, torch.Tensor]:
    """Load an actor state dict with ``weights_only=True`` and check it against ``expected``.

    Raises
    ------
    PolicyFileError
        when the file is missing or unreadable, is not a mapping of tensors, lacks or
        adds a key, or holds a tensor of another shape or a non-finite value; the message
        names the file and the key.
    """
    path = Path(path)
    if not path.exists():
        raise PolicyFileError(f"{path}: policy file not found (run `make train`)")
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as err:  # pickle, zip and weights-only errors alike
        raise PolicyFileError(
            f"{path}: not a weights-only loadable state dict ({type(err).__name__})"
        ) from None
    if not isinstance(state, Mapping):
        raise PolicyFileError(f"{path}: expected an actor state dict, got a {type(state).__name__}")
    missing = [k for k in expected if k not in state]
    if missing:
        raise PolicyFileError(f"{path}: missing actor parameter {missing[0]!r}")
    extra = [k for k in state if k not in expected]
    if extra:
        raise PolicyFileError(
            f"{path}: unexpected key {extra[0]!r} (not an actor state dict of this network)"
        )
    for key, shape in expected.items():
        value = state[key]
        if not isinstance(value, torch.Tensor):
            raise PolicyFileError(f"{path}: {key!r} is a {type(value).__name__}, not a tensor")
        if value.shape != shape:
            raise PolicyFileError(
                f"{path}: {key!r} has shape {tuple(value.shape)}, expected {tuple(shape)}"
            )
        if not torch.isfinite(value).all():
            raise PolicyFileError(f"{path}: {key!r} holds non-finite values")
    return dict(state)


class GainSchedulePolicy:
    """Deterministic actor group in numpy: ``(3, 6)`` observation -> ``(3, 3)`` action in [-1, 1].

    Parameters
    ----------
    layers : ``[(W (3, in, out), b (3, 1, out)), ...]``, input layer first.
    activation : hidden activation (``relu``, ``tanh``, ``elu``).
    """

    def __init__(
        self, layers: list[tuple[np.ndarray, np.ndarray]], activation: str = "relu"
    ) -> None:
        self.layers = [
            (np.ascontiguousarray(w, dtype=np.float32), np.ascontiguousarray(b, dtype=np.float32))
            for w, b in layers
        ]
        first, last = self.layers[0][0], self.layers[-1][0]
        if first.shape[:2] != (N_AGENTS, OBS_DIM) or last.shape[-1] != ACTION_DIM:
            raise PolicyFileError(
                f"actor maps {first.shape[1]} to {last.shape[-1]} per agent, "
                f"expected {OBS_DIM} to {ACTION_DIM}"
            )
        self.activation = activation
        self._x = np.zeros((N_AGENTS, 1, OBS_DIM), dtype=np.float32)

    @classmethod
    def from_state_dict(
        cls, state: Mapping[str, torch.Tensor], meta: Mapping[str, Any]
    ) -> GainSchedulePolicy:
        actor = actor_from_meta(meta)
        actor.load_state_dict(state, strict=True)
        layers = [(w.numpy(), b.numpy()) for w, b in network_layers(actor.module[0])]
        return cls(layers, str(meta["activation"]))

    def act(self, observation: np.ndarray) -> np.ndarray:
        """:math:`u = \\tanh(\\mathrm{MLP}_j(s_j))` per agent; ``observation`` ``(3, 6)``."""
        self._x[:, 0, :] = observation
        h = agent_mlp_forward_numpy(self.layers, self._x, self.activation)
        return np.tanh(h[:, 0, :]).astype(np.float64)


def load_policy(
    policy_path: str | Path, meta_path: str | Path | None = None
) -> tuple[GainSchedulePolicy, dict]:
    """Validated policy and its description (``policy.json`` beside ``policy.pt`` by default)."""
    policy_path = Path(policy_path)
    meta = read_policy_meta(meta_path or policy_path.with_suffix(".json"))
    state = load_actor_state(policy_path, expected_actor_shapes(meta))
    return GainSchedulePolicy.from_state_dict(state, meta), meta


class TD3GainScheduler:
    """The evaluation's gain scheduler: task observation + controller -> ``(3, 3)`` action.

    Builds each agent's observation exactly as the training env does
    (:func:`sts_repro.rl.env.agent_observation`, with the scales stored in
    ``policy.json``) and returns the deterministic actor's action; the rollout maps it to
    gain scales ``1 + 0.5 u``.
    """

    def __init__(
        self, policy: GainSchedulePolicy, obs_scale: np.ndarray, name: str = "td3"
    ) -> None:
        self.policy = policy
        self.obs_scale = np.asarray(obs_scale, dtype=np.float32).reshape(OBS_DIM)
        self.name = name
        self._obs = np.zeros((N_AGENTS, OBS_DIM), dtype=np.float32)

    def __call__(self, task_obs: Mapping[str, np.ndarray], controller: Any) -> np.ndarray:
        obs = _agent_observation(
            task_obs["joint_angles"],
            task_obs["joint_velocities"],
            task_obs["reference_angles"],
            task_obs["reference_velocities"],
            task_obs["torque"],
            float(task_obs["phase_fraction"][0]),
            controller.k1,
            self.obs_scale,
            self._obs,
        )
        return self.policy.act(obs)


@numba.njit(cache=True)
def _agent_observation(
    q: np.ndarray,
    qd: np.ndarray,
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    torque: np.ndarray,
    rho: float,
    k1: np.ndarray,
    obs_scale: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """:func:`~sts_repro.rl.env.agent_observation` of the task's observation (its ``(2, 3)``
    ``q, qd, torque``, ``(3,)`` references, the phase fraction ``rho``) into ``out``: the
    same operations in the same order, so the same float32 bits, in one compiled call
    (numpy's two dozen small operations cost more than the actor, once per agent step).

    Per joint ``j``, legs ``r, l``: ``e1 = c (q - q_d)``, ``e2 = c (qd - qd_d) + k1 e1``
    (``c`` = 180/pi), ``out[j] = [mean e1, mean e2, mean c q, c q_d, mean tau, rho] /
    obs_scale``, each mean ``0.5 (r + l)``, each entry rounded to float32 before the
    division (in float32, or in float64 for a float64 ``obs_scale``, as numpy's).
    """
    for j in range(q.shape[1]):
        e1_r = (q[0, j] - q_ref[j]) * _RAD2DEG
        e1_l = (q[1, j] - q_ref[j]) * _RAD2DEG
        e2_r = (qd[0, j] - qd_ref[j]) * _RAD2DEG + k1[j] * e1_r
        e2_l = (qd[1, j] - qd_ref[j]) * _RAD2DEG + k1[j] * e1_l
        out[j, 0] = 0.5 * (e1_r + e1_l)
        out[j, 1] = 0.5 * (e2_r + e2_l)
        out[j, 2] = 0.5 * (q[0, j] * _RAD2DEG + q[1, j] * _RAD2DEG)
        out[j, 3] = q_ref[j] * _RAD2DEG
        out[j, 4] = 0.5 * (torque[0, j] + torque[1, j])
        out[j, 5] = rho
        for i in range(out.shape[1]):
            out[j, i] = out[j, i] / obs_scale[i]
    return out


def _gain_mismatch(trained: Mapping[str, Any], used: Mapping[str, Any]) -> str | None:
    for key in ("a", "k1", "k2", "k_r", "error_unit", "printed_sign"):
        if key in trained and key in used and trained[key] != used[key]:
            return key
    return None


def load_gain_scheduler(
    scheduler_cfg: Mapping[str, Any], seed: int, controller_cfg: Mapping[str, Any] | None = None
) -> TD3GainScheduler:
    """The scheduler of one trained seed, from the ``scheduler`` node of a controller config.

    ``scheduler_cfg.policy_path`` holds ``{seed}`` (e.g.
    ``artifacts/training/seed_{seed}/policy.pt``). When the controller the policy was
    trained with differs in a nominal gain from ``controller_cfg``, a warning names it.
    """
    path = Path(str(scheduler_cfg["policy_path"]).format(seed=int(seed)))
    policy, meta = load_policy(path)
    scale_node = meta["env"].get("obs_scale", {})
    try:
        obs_scale = np.array([float(scale_node[n]) for n in OBSERVATION_NAMES])
    except (KeyError, TypeError, ValueError):
        raise PolicyFileError(
            f"{path.with_suffix('.json')}: env.obs_scale lacks one of {OBSERVATION_NAMES}"
        ) from None
    if controller_cfg is not None and "controller" in meta:
        used = (
            OmegaConf.to_container(controller_cfg, resolve=True)
            if OmegaConf.is_config(controller_cfg)
            else dict(controller_cfg)
        )
        key = _gain_mismatch(meta["controller"], used)
        if key is not None:
            trained = meta["controller"][key]
            logger.warning(
                "%s was trained with controller.%s=%r, evaluated with %r",
                path,
                key,
                trained,
                used[key],
            )
    return TD3GainScheduler(policy, obs_scale, name=f"td3_seed{seed}")
