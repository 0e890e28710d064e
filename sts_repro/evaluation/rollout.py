"""One closed-loop episode on the plant, recorded: the code path of evaluation and sweep.

The rollout steps the same dm-control environment the RL agents train in
(:func:`sts_repro.task.make_environment`): a gain scheduler, when present, acts every
``control_timestep_s`` and the low-level controller runs at every physics tick.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sts_repro.controllers.base import Controller
from sts_repro.controllers.schedule import gain_scale_from_action
from sts_repro.reference.trajectory import Reference
from sts_repro.task import Disturbance, SitToStand, SitToStandPhysics, make_environment

# A gain scheduler maps the task's observation (an OrderedDict, see
# SitToStand.get_observation) and the controller to the (3, 3) action in [-1, 1].
GainScheduler = Callable[[dict, Controller], np.ndarray]


@dataclass
class Rollout:
    """A recorded episode.

    Attributes
    ----------
    controller : the controller's name (a table row).
    t : (K,) s, every physics tick from 0 to the end or to divergence.
    q : (K, 2, 3) measured joint angles, rad.
    q_ref : (K, 3) reference angles, rad (both legs).
    torque : (K, 2, 3) applied torque over the tick ending at ``t``, Nm.
    qpos : (K, nq) MuJoCo ``qpos`` (for the 3D scene and the video).
    phase : (K,) phase index of the reference.
    gain_scale : (K, 3, 3) gain scales [joint, (k1, k2, K_r)] in force at each tick, or
        ``None`` for a controller without a schedule.
    diverged : the run stopped early on a non-finite state or an error past the bound.
    diverged_time_s : when it did, else ``None``.
    """

    controller: str
    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    torque: np.ndarray
    qpos: np.ndarray
    phase: np.ndarray
    gain_scale: np.ndarray | None
    diverged: bool
    diverged_time_s: float | None

    @property
    def error(self) -> np.ndarray:
        """(K, 2, 3) tracking error ``q - q_ref``, rad."""
        return self.q - self.q_ref[:, None, :]

    def to_npz_dict(self) -> dict[str, np.ndarray]:
        """Arrays for a compressed ``.npz`` (angles and errors also in degrees)."""
        arrays = {
            "t": self.t,
            "q": self.q,
            "q_ref": self.q_ref,
            "error_deg": np.rad2deg(self.error),
            "torque_nm": self.torque,
            "qpos": self.qpos,
            "phase": self.phase,
            "diverged": np.array(self.diverged),
            "diverged_time_s": np.array(
                np.nan if self.diverged_time_s is None else self.diverged_time_s
            ),
        }
        if self.gain_scale is not None:
            arrays["gain_scale"] = self.gain_scale
        return arrays


def simulate(
    physics: SitToStandPhysics,
    controller: Controller,
    reference: Reference,
    disturbance: Disturbance | None = None,
    scheduler: GainScheduler | None = None,
    error_bound_rad: float = np.deg2rad(30.0),
    control_timestep_s: float = 0.02,
    name: str | None = None,
) -> Rollout:
    """Run one episode from the seated keyframe and return its record.

    Parameters
    ----------
    physics : the plant (its state is reset to the ``seated`` keyframe).
    controller : the low-level controller, run at the physics rate.
    reference : the trajectory to track, sampled at the physics rate.
    disturbance : an optional external joint torque window.
    scheduler : an optional gain scheduler acting every ``control_timestep_s``; requires
        a controller with ``set_gain_scale``.
    error_bound_rad : a tracking error beyond this marks the run diverged.
    name : the row name, default ``controller.name``.
    """
    task = SitToStand(reference, controller, disturbance, error_bound_rad, record=True)
    if scheduler is not None and not task.schedules_gains:
        raise ValueError(f"controller {controller.name!r} has no gain schedule input")
    env = make_environment(physics, task, control_timestep_s)
    time_step = env.reset()
    ticks_per_action = round(control_timestep_s / physics.timestep())
    scales = []
    idle = np.zeros(env.action_spec().shape)
    while not time_step.last():
        if scheduler is not None:
            action = scheduler(time_step.observation, controller)
            time_step = env.step(action)
            scales.append(gain_scale_from_action(action))
        else:
            time_step = env.step(idle)
    loop = task.closed_loop
    log = loop.log()
    k = len(log["t"])
    gain_scale = None
    if scheduler is not None:
        # The scale chosen at an agent step holds over its ticks; tick 0 precedes any action.
        per_tick = np.repeat(np.stack(scales), ticks_per_action, axis=0)
        gain_scale = np.concatenate([per_tick[:1], per_tick])[:k]
    return Rollout(
        controller=name or controller.name,
        t=log["t"],
        q=log["q"],
        q_ref=reference.q[:k].copy(),
        torque=log["torque"],
        qpos=log["qpos"],
        phase=reference.phase[:k].copy(),
        gain_scale=gain_scale,
        diverged=loop.diverged,
        diverged_time_s=loop.diverged_time_s,
    )
