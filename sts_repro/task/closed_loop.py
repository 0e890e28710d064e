"""The 1 kHz closed loop: a low-level controller run at the physics rate, with the
human's servos, the sensing and actuation models and the disturbance in every tick."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from sts_repro.controllers.base import Controller
from sts_repro.joints import JOINTS, SIDES
from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.task.actuation import Actuation
from sts_repro.task.disturbance import Disturbance
from sts_repro.task.human import HumanAssist
from sts_repro.task.levels import _whole_ticks
from sts_repro.task.physics import _NO_CONSTRAINTS, SitToStandPhysics
from sts_repro.task.sensing import Sensing
from sts_repro.task.tick import (
    _command,
    _gather_sensed_state_and_hold_human,
    _gather_state_and_hold_human,
)

if TYPE_CHECKING:
    from sts_repro.reference.trajectory import Reference

_BAD_QACC = mujoco.mjtWarning.mjWARN_BADQACC
DIVERGENCE_CHECK_TICKS = 10
"""Ticks between divergence checks of the closed loop (10 ms at 1 kHz)."""


class ClosedLoop:
    """Runs a :class:`~sts_repro.controllers.base.Controller` at every physics tick.

    Each tick: ``mj_step1`` (positions, velocities, ``M(q)``, bias forces at the current
    state), the human's servos towards the reference's human joints' sample, the
    controller's torque from time, state and the reference sample, the actuator
    limits, the disturbance in ``qfrc_applied``, then ``mj_step2``. The run stops as
    diverged when the state becomes non-finite or a tracking error of the exoskeleton's
    joints exceeds ``error_bound_rad``.

    With ``record=True`` every tick's time, state and actuator forces are kept in
    preallocated arrays (see :meth:`log`).

    The ``q`` and ``qd`` a controller receives are the loop's own ``(2, 3)`` buffers,
    refilled every tick (no allocation on the hot path): a controller that keeps them
    beyond the call must copy them. They hold the sensed state (the plant's
    :class:`Sensing`); the divergence check reads the true one. The plant's
    :class:`Actuation` and :class:`HumanAssist` act between the controller's command and
    ``mj_step2`` (:func:`_command`).
    """

    def __init__(
        self,
        physics: SitToStandPhysics,
        controller: Controller,
        reference: Reference,
        disturbance: Disturbance | None = None,
        error_bound_rad: float = np.deg2rad(30.0),
        record: bool = True,
    ) -> None:
        if abs(reference.dt_s - physics.timestep()) > 1e-9:
            raise ValueError(
                f"reference sampled every {reference.dt_s} s but the physics steps "
                f"{physics.timestep()} s: resample the reference at the physics rate"
            )
        if disturbance is not None:
            disturbance.check_within(reference.duration_s)
        if not error_bound_rad > 0:
            raise ValueError(f"error bound must be positive, got {error_bound_rad}")
        self.physics = physics
        self.controller = controller
        self.reference = reference
        self.disturbance = disturbance
        self.error_bound_rad = float(error_bound_rad)
        self.record = record
        n = len(reference)
        self.n_ticks = n - 1  # ticks from t[0] to t[-1]
        self._m = physics.model.ptr
        self._d = physics.data.ptr
        self._qpos_index = physics.qpos_index
        self._dof_index = physics.dof_index
        if not np.array_equal(physics.actuator_index.ravel(), np.arange(6)):
            raise PlantConfigError("actuators must be declared in ACTUATED_JOINTS order")
        # Views of the MjData arrays the tick touches (each attribute access of MjData
        # builds a new view, ~0.25 us), made once like the handles above; ctrl as (2, 3)
        # in ACTUATED_JOINTS order, so the controller's torque is assigned without ravel().
        d = self._d
        self._views = (
            d.qpos,
            d.qvel,
            d.actuator_force,
            d.ctrl[:6].reshape(2, 3),
            d.qfrc_applied,
            d.warning[_BAD_QACC],
        )
        # The human servos' inputs: (qpos address, dof address, actuator) of each human
        # joint (k, 3), [K, B] (k, 2), the reference's angle and velocity of each per tick
        # (N, k, 2), MuJoCo's bias forces.
        columns = physics.human_columns
        self._human = (
            np.column_stack(
                [physics.human_qpos_index, physics.human_dof_index, physics.human_actuator_index]
            ),
            physics.human_servo_gains,
            np.ascontiguousarray(
                np.stack([reference.human_q[:, columns], reference.human_qd[:, columns]], axis=-1)
            ),
            d.qfrc_bias,
            d.ctrl,
        )
        # The measured (2, 3) joint angles and velocities, refilled every tick.
        self._q = np.empty((2, 3))
        self._qd = np.empty((2, 3))
        if disturbance is not None:
            sides = [SIDES.index(s) for s in disturbance.sides]
            self._disturbance_dofs = physics.dof_index[sides, JOINTS.index(disturbance.joint)]
            self._disturbance_ticks = (
                round(disturbance.start_s / reference.dt_s),
                round((disturbance.start_s + disturbance.duration_s) / reference.dt_s),
            )
        self._init_sensing(physics.sensing)
        self._init_command(physics.actuation, physics.human)
        if record:
            self._qpos = np.zeros((n, physics.model.nq))
            self._qvel = np.zeros((n, physics.model.nv))
            self._force = np.zeros((n, physics.model.nu))
        self.reset()

    def _init_sensing(self, sensing: Sensing) -> None:
        """The sensing kernel's arrays, or ``None`` for ideal sensing (the old kernel).

        ``params`` = :meth:`Sensing.kernel_params`; ``state`` = (the last sensed angle,
        NaN before the first; the filtered velocity); the true state in ``_q_true``,
        ``_qd_true``.
        """
        self.sensing = sensing
        self._q_true = np.empty((2, 3))
        self._qd_true = np.empty((2, 3))
        if sensing.ideal:
            self._sensing = None
            return
        params = sensing.kernel_params(self.physics.timestep())
        self._noise_std_rad = np.deg2rad([sensing.angle_noise_deg, sensing.velocity_noise_deg_s])
        self._noise_rng = np.random.default_rng(sensing.seed)
        self._sensing = (params, np.empty((2, 2, 3)), np.zeros((0, 2, 2, 3)))

    def _init_command(self, actuation: Actuation, human: HumanAssist) -> None:
        """The command kernel's arrays, or ``None`` when actuation is ideal and the human
        passive (the old path: ``ctrl`` = the command, the disturbance switched in Python).

        ``params`` = :meth:`Actuation.kernel_params`; the delay's ring buffer
        ``(d, 2, 3)``; the lag's state; ``external`` ``(n_ticks, 2, 3)``, every tick's
        joint torques in ``qfrc_applied`` (the human's plus the disturbance), or empty
        when there are none.
        """
        self.actuation, self.human = actuation, human
        physics, dt = self.physics, self.physics.timestep()
        self.human_torque: np.ndarray | None = None
        if actuation.ideal and human.passive:
            self._command = None
            return
        delay = _whole_ticks(actuation.delay_ms, dt, "actuation.delay_ms")
        params = actuation.kernel_params(dt)
        external = np.zeros((0, 2, 3))
        if not human.passive or self.disturbance is not None:
            external = np.zeros((self.n_ticks, 2, 3))
        if not human.passive:
            lag = _whole_ticks(human.delay_ms, dt, "human.delay_ms")
            required = self.required_torque()
            ticks = np.maximum(np.arange(self.n_ticks) - lag, 0)
            self.human_torque = human.assist_fraction * np.repeat(
                required[ticks, None, :], 2, axis=1
            )
            external += self.human_torque
        if self.disturbance is not None:
            on, off = self._disturbance_ticks
            sides = [SIDES.index(s) for s in self.disturbance.sides]
            external[on:off, sides, JOINTS.index(self.disturbance.joint)] += (
                self.disturbance.magnitude_nm
            )
        self._command = (
            physics.torque_limits_nm(),
            params,
            np.zeros((delay, 2, 3)),
            np.zeros((2, 3)),
            external,
        )

    def required_torque(self) -> np.ndarray:
        """``(N, 3)`` per-side joint torque the reference needs on the plant, Nm.

        ``mj_inverse`` at the reference's states (:meth:`SitToStandPhysics.reference_states`,
        both legs at its angles, velocities and accelerations, the human's joints at their
        own)
        with the constraints off: the tree's ``M qacc + qfrc_bias - qfrc_passive``, no
        seat force. The weld does no work along the symmetric motion, so each leg's
        share is half the sum over the two legs' dofs of a joint type (as
        :meth:`SitToStandPhysics.closed_loop_dynamics`).
        """
        physics = self.physics
        model = physics.model.ptr
        data = mujoco.MjData(model)
        qpos, qvel, qacc = physics.reference_states(self.reference)
        torque = np.empty((len(qpos), 3))
        right, left = physics.dof_index
        saved = model.opt.disableflags
        model.opt.disableflags = saved | _NO_CONSTRAINTS
        # Views made once (each MjData attribute access builds a new one).
        state, inverse = (data.qpos, data.qvel, data.qacc), data.qfrc_inverse
        try:
            for k in range(len(qpos)):
                state[0][:], state[1][:], state[2][:] = qpos[k], qvel[k], qacc[k]
                mujoco.mj_inverse(model, data)
                torque[k] = inverse[right]
                torque[k] += inverse[left]
        finally:
            model.opt.disableflags = saved
        torque *= 0.5
        return torque

    def reset(self) -> None:
        """Start a new episode at tick 0 (the physics must already be at its initial state)."""
        self.tick = 0
        self.diverged = False
        self.diverged_time_s: float | None = None
        self.last_torque = np.zeros((2, 3))
        self._bad_qacc_count = self._d.warning[_BAD_QACC].number
        if self._sensing is not None:
            params, state, _ = self._sensing
            state[0] = np.nan  # no earlier angle: the first difference is zero
            state[1] = 0.0
            noise = np.zeros((0, 2, 2, 3))
            if self._noise_std_rad.any():
                draw = self._noise_rng.standard_normal((self.n_ticks, 2, 2, 3))
                noise = draw * self._noise_std_rad[None, :, None, None]
            self._sensing = (params, state, noise)
        if self._command is not None:
            self._command[2][...] = 0.0  # nothing commanded before the episode
            self._command[3][...] = 0.0
        self.controller.reset()
        if self.record:
            self._qpos[0] = self._d.qpos
            self._qvel[0] = self._d.qvel
            self._force[0] = 0.0

    @property
    def done(self) -> bool:
        return self.diverged or self.tick >= self.n_ticks

    @property
    def time_s(self) -> float:
        return float(self.reference.t[self.tick])

    def run(self, n_ticks: int) -> None:
        """Advance up to ``n_ticks`` ticks; stops early at the end or on divergence.

        MuJoCo clamps ``ctrl`` to each actuator's ``ctrlrange`` (the torque limits), so
        the applied torque is ``actuator_force``. Divergence is checked every
        :data:`DIVERGENCE_CHECK_TICKS` ticks on the measured state (a NaN fails the
        comparison; MuJoCo's bad-acceleration auto-reset is caught by its warning count).
        """
        if self.done:
            return
        start = self.tick
        self.tick = self._run_ticks(start, min(start + n_ticks, self.n_ticks))
        force = self._views[2]
        self.last_torque = force[:6].reshape(2, 3).copy()

    def _tick_kernels(self) -> tuple:
        """The kernels of :meth:`_run_ticks` with their arguments, made once per run.

        Returns
        -------
        gather : the state kernel: :func:`_gather_state_and_hold_human` with ideal sensing,
            else :func:`_gather_sensed_state_and_hold_human`.
        head, tail : its arguments before the tick number and after it.
        q_true : the true ``(2, 3)`` joint angles, which the divergence check reads.
        command : the arguments of :func:`_command` between the torque and the tick
            number, or ``None`` for the ideal path (``ctrl`` = the command).
        """
        qpos, qvel, _, ctrl, applied, _ = self._views
        human_index, human_gains, human_ref, bias, ctrl_all = self._human
        if self._sensing is None:
            gather, q_true, qd_true = _gather_state_and_hold_human, self._q, self._qd
            tail = (ctrl_all,)
        else:
            gather = _gather_sensed_state_and_hold_human
            q_true, qd_true = self._q_true, self._qd_true
            tail = (ctrl_all, self._q, self._qd, *self._sensing)
        head = (qpos, qvel, self._qpos_index, self._dof_index, q_true, qd_true, bias)
        head += (human_index, human_gains, human_ref)
        command = None
        if self._command is not None:
            command = (ctrl, applied, self._dof_index, *self._command)
        return gather, head, tail, q_true, command

    def _run_ticks(self, start: int, stop: int) -> int:
        """Ticks ``start`` to ``stop`` (exclusive) of the class docstring; returns the tick
        reached: ``stop``, or the tick at which the run diverged."""
        m, d = self._m, self._d
        ref = self.reference
        ref_t, ref_q, ref_qd, ref_qdd = ref.t, ref.q, ref.qd, ref.qdd
        torque_fn = self.controller.torque
        bound = self.error_bound_rad
        qpos, qvel, force, ctrl, applied, bad_qacc = self._views
        bad_qacc_count = self._bad_qacc_count
        step1, step2, max_reduce = mujoco.mj_step1, mujoco.mj_step2, np.maximum.reduce
        check_every = DIVERGENCE_CHECK_TICKS
        record = self.record
        if record:
            log_qpos, log_qvel, log_force = self._qpos, self._qvel, self._force
        if self.disturbance is not None:
            dofs = self._disturbance_dofs
            on_tick, off_tick = self._disturbance_ticks
            magnitude = self.disturbance.magnitude_nm
        else:
            on_tick = off_tick = -1
        q, qd = self._q, self._qd
        gather, head, tail, q_true, command = self._tick_kernels()
        for k in range(start, stop):
            step1(m, d)
            gather(*head, k, *tail)
            if k % check_every == 0 and not (
                max_reduce(np.abs(q_true - ref_q[k]), axis=None) <= bound
                and bad_qacc.number == bad_qacc_count
            ):
                self.diverged = True
                self.diverged_time_s = float(ref_t[k])
                return k
            if command is None:
                ctrl[...] = torque_fn(ref_t[k], q, qd, ref_q[k], ref_qd[k], ref_qdd[k])
                if k == on_tick:
                    applied[dofs] = magnitude
                elif k == off_tick:
                    applied[dofs] = 0.0
            else:
                _command(torque_fn(ref_t[k], q, qd, ref_q[k], ref_qd[k], ref_qdd[k]), *command, k)
            step2(m, d)
            if record:
                log_qpos[k + 1] = qpos
                log_qvel[k + 1] = qvel
                log_force[k + 1] = force
        return stop

    def measured_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the ``(2, 3)`` joint angles and velocities a controller sees now: the
        plant's state with ideal sensing (and before the first tick), else the last
        tick's sensed state."""
        if self._sensing is None or self.tick == 0:
            return self.physics.joint_angles(), self.physics.joint_velocities()
        return self._q.copy(), self._qd.copy()

    def log(self) -> dict[str, np.ndarray]:
        """Recorded arrays up to the current tick: ``t``; ``q``, ``qd`` (2, 3 per tick);
        ``torque`` (the exoskeleton's, Nm, applied over the tick that ended at ``t``; zero
        at tick 0); ``trunk_torque`` (the human's trunk servo, Nm, likewise) and
        ``arm_torque`` (the arms' servos, ``(K, 4)`` in
        :data:`~sts_repro.model.builder.HUMAN_HINGES` order after the lumbar); the raw
        ``qpos``, ``qvel`` and ``actuator_force`` (all actuators, the servo's included);
        with a helping human (:class:`HumanAssist`), ``human_torque`` (2, 3 per tick,
        Nm, likewise; not in ``torque``)."""
        if not self.record:
            raise RuntimeError("this closed loop was built with record=False")
        end = self.tick + 1
        qpos, qvel, force = self._qpos[:end], self._qvel[:end], self._force[:end]
        log = {
            "t": self.reference.t[:end].copy(),
            "q": qpos[:, self._qpos_index],
            "qd": qvel[:, self._dof_index],
            "torque": force[:, :6].reshape(end, 2, 3).copy(),
            "trunk_torque": force[:, self.physics.trunk_actuator_index].copy(),
            "arm_torque": force[:, self.physics.human_actuator_index[1:]].copy(),
            "qpos": qpos.copy(),
            "qvel": qvel.copy(),
            "actuator_force": force.copy(),
        }
        if self.human_torque is not None:
            human = np.zeros((end, 2, 3))
            human[1:] = self.human_torque[: end - 1]
            log["human_torque"] = human
        return log
