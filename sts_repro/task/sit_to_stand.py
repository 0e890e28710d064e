"""The sit-to-stand Task: the episode from the seated keyframe, the agent's action (a
gain schedule) and observation, and the dm-control environment around it."""

from __future__ import annotations

import collections
from typing import TYPE_CHECKING

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from sts_repro.controllers.base import Controller
from sts_repro.controllers.schedule import gain_scale_from_action
from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.model.builder import HUMAN_HINGES
from sts_repro.task.closed_loop import ClosedLoop
from sts_repro.task.disturbance import Disturbance
from sts_repro.task.physics import SitToStandPhysics

if TYPE_CHECKING:
    from sts_repro.reference.trajectory import Reference

START_TOLERANCE_RAD = 1e-9
"""How far the plant's seated keyframe may lie from the reference's first sample."""


def check_start(physics: SitToStandPhysics, reference: Reference) -> None:
    """Refuse a plant whose seated keyframe is not the reference's first sample.

    The episode starts at that keyframe, so this is what makes every run start with zero
    tracking error; build the plant with
    ``SitToStandPhysics.from_config(plant_cfg, reference.seated_posture_deg())``.
    """
    legs, _ = physics.seated_posture()
    human = physics.seated_human_posture()
    seated_rad = np.append(legs, human)
    start = np.append(reference.q[0], reference.human_q[0, physics.human_columns])
    if not np.all(np.abs(seated_rad - start) <= START_TOLERANCE_RAD):
        seated = ", ".join(f"{v:.2f}" for v in np.rad2deg(seated_rad))
        first = ", ".join(f"{v:.2f}" for v in np.rad2deg(start))
        names = ", ".join(["hip", "knee", "ankle", *(joint for joint, _ in HUMAN_HINGES)])
        raise PlantConfigError(
            f"the plant's seated keyframe ({names} {seated} deg) is not the "
            f"reference's first sample ({first} deg): build it from the reference"
        )


class SitToStand(base.Task):
    """Track a sit-to-stand reference from the seated keyframe (its first sample).

    The agent (if any) acts every ``control_timestep_s``; between its actions the
    low-level controller runs at the physics rate inside :class:`ClosedLoop`. With a
    controller that accepts a gain schedule (``set_gain_scale``), the action is the
    ``(3, 3)`` array ``u`` in ``[-1, 1]`` (joint x [k1, k2, K_r]) mapped to gain scales
    ``1 + 0.5 u`` (the paper's Eqs. 27-29); otherwise the action is empty.
    """

    def __init__(
        self,
        reference: Reference,
        controller: Controller,
        disturbance: Disturbance | None = None,
        error_bound_rad: float = np.deg2rad(30.0),
        record: bool = True,
        random=None,
    ) -> None:
        super().__init__(random=random)
        self.reference = reference
        self.controller = controller
        self.disturbance = disturbance
        self.error_bound_rad = error_bound_rad
        self.record = record
        self.closed_loop: ClosedLoop | None = None
        self.schedules_gains = hasattr(controller, "set_gain_scale")
        self.gain_scale: np.ndarray | None = None  # the (3, 3) scale of the last action

    def initialize_episode(self, physics: SitToStandPhysics) -> None:
        physics.reset_to_keyframe("seated")
        if self.closed_loop is None or self.closed_loop.physics is not physics:
            check_start(physics, self.reference)
            self.closed_loop = ClosedLoop(
                physics,
                self.controller,
                self.reference,
                self.disturbance,
                self.error_bound_rad,
                self.record,
            )
        physics.closed_loop = self.closed_loop
        self.closed_loop.reset()

    def action_spec(self, physics: SitToStandPhysics) -> specs.BoundedArray:
        shape = (3, 3) if self.schedules_gains else (0,)
        return specs.BoundedArray(shape, np.float64, -1.0, 1.0, name="gain_action")

    def before_step(self, action: np.ndarray, physics: SitToStandPhysics) -> None:
        if self.schedules_gains:
            self.gain_scale = gain_scale_from_action(action)
            self.controller.set_gain_scale(self.gain_scale)

    def get_observation(self, physics: SitToStandPhysics) -> collections.OrderedDict:
        loop = self.closed_loop
        k = min(loop.tick, len(self.reference) - 1)
        obs = collections.OrderedDict()
        angles, velocities = loop.measured_state()
        obs["joint_angles"] = angles
        obs["joint_velocities"] = velocities
        obs["reference_angles"] = self.reference.q[k].copy()
        obs["reference_velocities"] = self.reference.qd[k].copy()
        obs["torque"] = np.array(loop.last_torque, copy=True)
        obs["phase_fraction"] = np.array([k / max(loop.n_ticks, 1)])
        return obs

    def get_reward(self, physics: SitToStandPhysics) -> float:
        """Negative mean squared tracking error, rad^2 (the RL env defines its own)."""
        k = min(self.closed_loop.tick, len(self.reference) - 1)
        err = self.closed_loop.true_joint_angles() - self.reference.q[k]
        np.square(err, out=err)
        # np.mean's own arithmetic (sum, then divide) without its Python wrapper.
        return -float(np.add.reduce(err, axis=None) / err.size)

    def get_termination(self, physics: SitToStandPhysics) -> float | None:
        loop = self.closed_loop
        if loop.diverged:
            return 0.0
        if loop.tick >= loop.n_ticks:
            return 1.0
        return None


def make_environment(
    physics: SitToStandPhysics,
    task: SitToStand,
    control_timestep_s: float = 0.02,
) -> control.Environment:
    """A dm-control environment in which the agent acts every ``control_timestep_s``."""
    ticks = control_timestep_s / physics.timestep()
    if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
        raise PlantConfigError(
            f"the physics timestep {physics.timestep()} s (plant.physics.timestep_s) does not "
            f"divide the agent step {control_timestep_s} s (control_timestep_s)"
        )
    return control.Environment(
        physics,
        task,
        n_sub_steps=round(ticks),
        time_limit=float("inf"),
        flat_observation=False,
    )
