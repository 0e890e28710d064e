"""One closed-loop episode on the plant, recorded: the code path of evaluation and sweep.

The rollout steps the same dm-control environment the RL agents train in
(:func:`sts_repro.task.make_environment`): a gain scheduler, when present, acts every
``control_timestep_s`` and the low-level controller runs at every physics tick (the
environment's step without the reward, which a rollout does not read); without one, the
episode is one step of its physics.
:func:`centre_of_pressure` replays a recorded run to find where the ground pushed on
the feet.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sts_repro.artifacts import write_npz
from sts_repro.controllers import error_unit_scale
from sts_repro.controllers.base import Controller
from sts_repro.controllers.schedule import action_from_gain_scale
from sts_repro.ground import CentreOfPressure, SupportPolygon, rollout_centre_of_pressure
from sts_repro.joints import JOINTS, SIDES
from sts_repro.reference.trajectory import Reference
from sts_repro.task import Disturbance, SitToStand, SitToStandPhysics, make_environment

# A gain scheduler maps the task's observation (an OrderedDict, see
# SitToStand.get_observation) and the controller to the (3, 3) action in [-1, 1].
GainScheduler = Callable[[dict, Controller], np.ndarray]

NPZ_ARRAYS: tuple[str, ...] = (
    "controller",
    "t",
    "q",
    "q_ref",
    "torque_nm",
    "qpos",
    "phase",
    "diverged",
    "diverged_time_s",
)
"""The arrays every rollout ``.npz`` holds (and ``error_deg``, ``seed``, ``gain_scale``,
the trunk's, the centre of pressure's and the estimator's when set, see
:meth:`Rollout.to_npz`)."""
_TRUNK_ARRAYS: dict[str, str] = {
    "trunk": "trunk",
    "trunk_ref": "trunk_ref",
    "trunk_torque": "trunk_torque_nm",
}
_COP_ARRAYS: tuple[str, ...] = ("cop_t", "cop_x", "cop_y", "cop_fz", "cop_support_m", "cop_dt_s")


_ESTIMATE_ARRAYS: tuple[str, ...] = ("f_hat", "f_true", "h_sq")


@dataclass
class EstimateRecord:
    """What an RBF-MFAC controller's estimator did over a run, per tick and leg.

    The ultra-local model of each joint is ``qdd = F + a tau`` (in the controller's
    ``error_unit``); the network estimates the lumped ``F``.

    Attributes
    ----------
    f_hat : (K, 2, 3) ``F-hat = W^T h`` in the torque over the tick ending at ``t``,
        ``error_unit``/s^2 (0 at tick 0, before the first command).
    f_true : (K, 2, 3) the lumped term that tick had, ``F = qdd - a tau`` with ``qdd``
        the plant's measured acceleration over the tick and ``tau`` the applied torque,
        ``error_unit``/s^2 (NaN at tick 0).
    h_sq : (K, 2, 3) the activation ``||h(x)||^2`` of that tick (NaN at tick 0).
    a : (3,) the model's input gain per joint type, ``error_unit``/s^2 per Nm.
    error_unit : ``"deg"`` or ``"rad"``.
    """

    f_hat: np.ndarray
    f_true: np.ndarray
    h_sq: np.ndarray
    a: np.ndarray
    error_unit: str

    def every(self, ticks: slice) -> EstimateRecord:
        return replace(self, **{name: getattr(self, name)[ticks] for name in _ESTIMATE_ARRAYS})


def estimate_record(
    controller: Controller, qd: np.ndarray, torque: np.ndarray, dt_s: float
) -> EstimateRecord | None:
    """The :class:`EstimateRecord` of a run of ``controller`` (None when it has no
    estimator), from its per-tick record (``record_estimate`` before the run), the
    measured joint velocities ``qd`` (K, 2, 3) rad/s and applied torques (K, 2, 3) Nm."""
    if not hasattr(controller, "estimate_record"):
        return None
    calls_f_hat, calls_h_sq = controller.estimate_record()
    k = len(qd)
    n = min(len(calls_f_hat), k - 1)
    f_hat = np.zeros((k, 2, 3))
    h_sq = np.full((k, 2, 3), np.nan)
    f_hat[1 : n + 1] = calls_f_hat[:n]
    h_sq[1 : n + 1] = calls_h_sq[:n]
    f_true = np.full((k, 2, 3), np.nan)
    qdd = np.diff(qd, axis=0) / dt_s * error_unit_scale(controller.error_unit)
    f_true[1:] = qdd - controller.a * torque[1:]
    return EstimateRecord(f_hat, f_true, h_sq, controller.a.copy(), controller.error_unit)


class RolloutFileError(ValueError):
    """A rollout ``.npz`` is unreadable or lacks an array (the message names the file)."""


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
    seed : the trained policy's seed of a scheduled controller, ``None`` for a controller
        without one.
    trunk, trunk_ref : (K,) measured and reference lumbar flexion, rad.
    trunk_torque : (K,) the human's trunk servo torque over the tick ending at ``t``, Nm
        (the plant's, not the exoskeleton's).
    arm_torque : (K, 4) the human's arm servos' torques (shoulders, then elbows, right
        first), Nm, for :func:`centre_of_pressure` (not in the ``.npz``).
    human_torque : (K, 2, 3) a helping person's joint torques over the tick ending at
        ``t`` (:class:`~sts_repro.task.human.HumanAssist`), Nm, for :func:`centre_of_pressure`
        (not in the ``.npz``; not the exoskeleton's), or ``None`` for a passive person.
    qvel : (K, nv) MuJoCo ``qvel``, for :func:`centre_of_pressure` (not in the ``.npz``).
    cop : where the ground pushed on the feet (:func:`centre_of_pressure`), when found.
    estimate : the RBF estimator's record (:class:`EstimateRecord`), for an RBF-MFAC run.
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
    seed: int | None = None
    trunk: np.ndarray | None = None
    trunk_ref: np.ndarray | None = None
    trunk_torque: np.ndarray | None = None
    arm_torque: np.ndarray | None = None
    human_torque: np.ndarray | None = None
    qvel: np.ndarray | None = None
    cop: CentreOfPressure | None = None
    estimate: EstimateRecord | None = None

    @property
    def error(self) -> np.ndarray:
        """(K, 2, 3) tracking error ``q - q_ref``, rad."""
        return self.q - self.q_ref[:, None, :]

    @property
    def run_name(self) -> str:
        """``<controller>``, or ``<controller>_seed<k>`` for a seeded run: the run's name in
        file names, rerun entity paths and legends (never read back; the fields are)."""
        return self.controller if self.seed is None else f"{self.controller}_seed{self.seed}"

    def every(self, stride: int) -> Rollout:
        """Every ``stride``-th tick of the record, from tick 0."""
        ticks = slice(None, None, stride)
        return replace(
            self,
            t=self.t[ticks],
            q=self.q[ticks],
            q_ref=self.q_ref[ticks],
            torque=self.torque[ticks],
            qpos=self.qpos[ticks],
            phase=self.phase[ticks],
            gain_scale=None if self.gain_scale is None else self.gain_scale[ticks],
            **{
                name: None if getattr(self, name) is None else getattr(self, name)[ticks]
                for name in (*_TRUNK_ARRAYS, "qvel")
            },
            estimate=None if self.estimate is None else self.estimate.every(ticks),
        )

    def to_npz(self, path: str | os.PathLike) -> Path:
        """Write the record to a compressed ``.npz``: :data:`NPZ_ARRAYS` (``controller`` a
        string, ``diverged_time_s`` NaN when it did not), the error in degrees as
        ``error_deg`` for readers of the file, and ``seed`` and ``gain_scale`` when set.
        :meth:`from_npz` reads it back."""
        arrays = {
            "controller": np.array(self.controller),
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
        if self.seed is not None:
            arrays["seed"] = np.array(self.seed)
        if self.gain_scale is not None:
            arrays["gain_scale"] = self.gain_scale
        for name, key in _TRUNK_ARRAYS.items():
            if getattr(self, name) is not None:
                arrays[key] = getattr(self, name)
        if self.estimate is not None:
            for name in _ESTIMATE_ARRAYS:
                arrays[f"estimate_{name}"] = getattr(self.estimate, name)
            arrays["estimate_a"] = self.estimate.a
            arrays["estimate_error_unit"] = np.array(self.estimate.error_unit)
        if self.cop is not None:
            support = self.cop.support
            arrays.update(
                cop_t=self.cop.t,
                cop_x=self.cop.x,
                cop_y=self.cop.y,
                cop_fz=self.cop.fz,
                cop_support_m=np.array(
                    [support.heel_x_m, support.toe_x_m, support.right_y_m, support.left_y_m]
                ),
                cop_dt_s=np.array(self.cop.dt_s),
                cop_outside_s=np.array(self.cop.seconds_outside),
            )
        return write_npz(path, arrays)

    @classmethod
    def from_npz(cls, path: str | os.PathLike) -> Rollout:
        """The record :meth:`to_npz` wrote to ``path``.

        Raises
        ------
        RolloutFileError
            When the file is not a readable ``.npz`` or lacks one of :data:`NPZ_ARRAYS`.
        """
        try:
            with np.load(path, allow_pickle=False) as arrays:
                data = {name: arrays[name] for name in arrays.files}
        except (OSError, ValueError) as error:
            raise RolloutFileError(f"{path}: not a readable .npz ({error})") from None
        missing = [name for name in NPZ_ARRAYS if name not in data]
        if missing:
            raise RolloutFileError(f"{path}: missing array {missing[0]!r}")
        diverged_time_s = float(data["diverged_time_s"])
        cop = None
        if all(name in data for name in _COP_ARRAYS):
            cop = CentreOfPressure(
                data["cop_t"],
                data["cop_x"],
                data["cop_y"],
                data["cop_fz"],
                SupportPolygon(*(float(v) for v in data["cop_support_m"])),
                float(data["cop_dt_s"]),
            )
        estimate = None
        if all(f"estimate_{name}" in data for name in (*_ESTIMATE_ARRAYS, "a", "error_unit")):
            estimate = EstimateRecord(
                *(data[f"estimate_{name}"] for name in _ESTIMATE_ARRAYS),
                a=data["estimate_a"],
                error_unit=str(data["estimate_error_unit"]),
            )
        return cls(
            controller=str(data["controller"]),
            t=data["t"],
            q=data["q"],
            q_ref=data["q_ref"],
            torque=data["torque_nm"],
            qpos=data["qpos"],
            phase=data["phase"],
            gain_scale=data.get("gain_scale"),
            diverged=bool(data["diverged"]),
            diverged_time_s=None if np.isnan(diverged_time_s) else diverged_time_s,
            seed=int(data["seed"]) if "seed" in data else None,
            **{name: data.get(key) for name, key in _TRUNK_ARRAYS.items()},
            cop=cop,
            estimate=estimate,
        )


def simulate(
    physics: SitToStandPhysics,
    controller: Controller,
    reference: Reference,
    disturbance: Disturbance | None = None,
    scheduler: GainScheduler | None = None,
    error_bound_rad: float = np.deg2rad(30.0),
    control_timestep_s: float = 0.02,
    seed: int | None = None,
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
    seed : the seed of the scheduler's trained policy, recorded with the run.
    """
    task = SitToStand(reference, controller, disturbance, error_bound_rad, record=True)
    if scheduler is not None and not task.schedules_gains:
        raise ValueError(f"controller {controller.name!r} has no gain schedule input")
    env = make_environment(physics, task, control_timestep_s)
    if hasattr(controller, "record_estimate"):
        controller.record_estimate(len(reference))
    time_step = env.reset()
    ticks_per_action = round(control_timestep_s / physics.timestep())
    scales = []
    idle = np.zeros(env.action_spec().shape)
    if scheduler is None and hasattr(controller, "constant_gain_scale"):
        idle = action_from_gain_scale(controller.constant_gain_scale)  # its constant schedule
    loop = task.closed_loop
    if scheduler is None:
        # No agent acts: the idle action's gain scale, which every agent step would set
        # again, set once, and the whole episode in one step of the physics (one compiled
        # call for the project's controllers, :mod:`sts_repro.task.block`).
        task.before_step(idle, physics)
        physics.step(loop.n_ticks)
    observation = time_step.observation
    while not loop.done and scheduler is not None:
        # dm-control's Environment.step (the action, the physics' ticks, the observation)
        # without the reward and the discount, which a rollout does not read.
        action = scheduler(observation, controller)
        task.before_step(action, physics)
        physics.step(ticks_per_action)
        observation = task.get_observation(physics)
        scales.append(task.gain_scale)
    log = loop.log()
    k = len(log["t"])
    gain_scale = None
    if scheduler is not None:
        # The scale chosen at an agent step holds over its ticks; tick 0 precedes any action.
        per_tick = np.repeat(np.stack(scales), ticks_per_action, axis=0)
        gain_scale = np.concatenate([per_tick[:1], per_tick])[:k]
    return Rollout(
        controller=controller.name,
        t=log["t"],
        q=log["q"],
        q_ref=reference.q[:k].copy(),
        torque=log["torque"],
        qpos=log["qpos"],
        phase=reference.phase[:k].copy(),
        gain_scale=gain_scale,
        diverged=loop.diverged,
        diverged_time_s=loop.diverged_time_s,
        seed=seed,
        trunk=log["qpos"][:, physics.trunk_qpos_index].copy(),
        trunk_ref=reference.trunk_q[:k].copy(),
        trunk_torque=log["trunk_torque"],
        arm_torque=log["arm_torque"],
        human_torque=log.get("human_torque"),
        qvel=log["qvel"],
        estimate=estimate_record(controller, log["qd"], log["torque"], physics.timestep()),
    )


def centre_of_pressure(
    physics: SitToStandPhysics,
    rollout: Rollout,
    disturbance: Disturbance | None = None,
    every: int = 10,
) -> CentreOfPressure:
    """Where the ground pushed on the feet during a recorded run, every ``every``-th tick.

    Each sampled tick is replayed on ``physics`` (the plant the run was on): its state,
    the exoskeleton's and the human servos' torques over it and the disturbance, if it
    was on, give the constraint forces the run had (see :mod:`sts_repro.ground`).
    """
    ctrl, qfrc_applied = replay_inputs(physics, rollout, disturbance)
    return rollout_centre_of_pressure(
        physics.model.ptr, rollout.t, rollout.qpos, rollout.qvel, ctrl, qfrc_applied, every
    )


def replay_inputs(
    physics: SitToStandPhysics, rollout: Rollout, disturbance: Disturbance | None = None
) -> tuple[np.ndarray, Callable[[int], np.ndarray]]:
    """What acted on the plant over each tick of a recorded run, to replay it.

    Returns ``ctrl`` ``(K, nu)``, the actuator forces logged at each tick (the
    exoskeleton's and the human servos'; tick ``k`` ran with ``ctrl[k + 1]``), and
    ``qfrc_applied(k)``, the ``(nv,)`` joint torques from outside the actuators over tick
    ``k``: the disturbance while it was on, and the torque of a helping person
    (:class:`~sts_repro.task.human.HumanAssist`).
    """
    if rollout.qvel is None or rollout.trunk_torque is None:
        raise ValueError(f"rollout {rollout.run_name!r} has no qvel or trunk torque to replay")
    model = physics.model.ptr
    k = len(rollout.t)
    ctrl = np.zeros((k, model.nu))
    ctrl[:, physics.actuator_index.ravel()] = rollout.torque.reshape(k, 6)
    ctrl[:, physics.trunk_actuator_index] = rollout.trunk_torque
    if rollout.arm_torque is not None:
        ctrl[:, physics.human_actuator_index[1:]] = rollout.arm_torque
    applied = np.zeros(model.nv)
    window, dofs, magnitude = (-1, -1), [], 0.0
    if disturbance is not None:
        dt = float(rollout.t[1] - rollout.t[0])
        window = (
            round(disturbance.start_s / dt),
            round((disturbance.start_s + disturbance.duration_s) / dt),
        )
        sides = [SIDES.index(side) for side in disturbance.sides]
        dofs = physics.dof_index[sides, JOINTS.index(disturbance.joint)]
        magnitude = disturbance.magnitude_nm

    human, human_dofs = rollout.human_torque, physics.dof_index

    def qfrc_applied(tick: int) -> np.ndarray:
        # The closed loop switches the disturbance on at its first tick, off at its last.
        applied[:] = 0.0
        if window[0] <= tick < window[1]:
            applied[dofs] = magnitude
        if human is not None:  # logged like the torques, over the tick that ended there
            applied[human_dofs] += human[tick + 1]
        return applied

    return ctrl, qfrc_applied
