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
from sts_repro.task.block import block_entry, compiled_block
from sts_repro.task.disturbance import Disturbance
from sts_repro.task.human import HumanAssist
from sts_repro.task.levels import _whole_ticks
from sts_repro.task.mujoco_c import address
from sts_repro.task.physics import _NO_CONSTRAINTS, SitToStandPhysics
from sts_repro.task.sensing import Sensing
from sts_repro.task.tick import DIVERGENCE_CHECK_TICKS, _tick_head, _tick_tail

if TYPE_CHECKING:
    from sts_repro.reference.trajectory import Reference

__all__ = ["DIVERGENCE_CHECK_TICKS", "ClosedLoop"]

_BAD_QACC = mujoco.mjtWarning.mjWARN_BADQACC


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
    ``mj_step2`` (:func:`~sts_repro.task.tick._command`).

    A tick is :func:`~sts_repro.task.tick._tick_head`, the controller's law,
    :func:`~sts_repro.task.tick._tick_tail`. For the project's own controllers
    (:func:`~sts_repro.task.block.compiled_block`) the ticks of a :meth:`run` are one
    compiled call, which calls MuJoCo's C ``mj_step1``/``mj_step2`` and the controller's
    compiled law; any other controller's ``torque`` is called from Python between the
    two kernels, tick by tick. Both do the same arithmetic in the same order.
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
        self._addresses = (address(self._m), address(self._d))
        self._qpos_index = physics.qpos_index
        self._dof_index = physics.dof_index
        if not np.array_equal(physics.actuator_index.ravel(), np.arange(6)):
            raise PlantConfigError("actuators must be declared in ACTUATED_JOINTS order")
        # Views of the MjData arrays the tick touches (each attribute access of MjData
        # builds a new view, ~0.25 us), made once like the handles above; ctrl and the
        # exoskeleton's forces as (2, 3) in ACTUATED_JOINTS order.
        d = self._d
        self._torque_view = d.actuator_force[:6].reshape(2, 3)
        self._views = (
            d.qpos,
            d.qvel,
            d.actuator_force,
            d.ctrl[:6].reshape(2, 3),
            d.qfrc_applied,
            d.warning.number[_BAD_QACC : _BAD_QACC + 1],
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
        self._q, self._qd = np.empty((2, 3)), np.empty((2, 3))
        # The window's dofs and (on, off) ticks; none and (-1, -1) without one.
        self._disturbance_dofs, self._disturbance_ticks = np.zeros(0, dtype=np.int64), (-1, -1)
        if disturbance is not None:
            sides = [SIDES.index(s) for s in disturbance.sides]
            self._disturbance_dofs = physics.dof_index[sides, JOINTS.index(disturbance.joint)]
            self._disturbance_ticks = (
                round(disturbance.start_s / reference.dt_s),
                round((disturbance.start_s + disturbance.duration_s) / reference.dt_s),
            )
        self._init_sensing(physics.sensing)
        self._init_command(physics.actuation, physics.human)
        rows = n if record else 0  # no rows: the tick kernels record nothing
        self._qpos = np.zeros((rows, physics.model.nq))
        self._qvel = np.zeros((rows, physics.model.nv))
        self._force = np.zeros((rows, physics.model.nu))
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
        self._bad_qacc_count = int(self._views[5][0])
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
        self._head, self._tail = self._tick_arrays()
        # The compiled block's entry and its law (one tuple), or None: ticks from Python.
        self._block = None
        compiled = compiled_block(self.controller)
        if compiled is not None:
            block, law = compiled
            ref = self.reference
            state = (self._head, self._tail, ref.q, ref.qd, ref.qdd, self._q, self._qd)
            self._block = (block_entry(block, state, law), law)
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
        stop = min(start + n_ticks, self.n_ticks)
        if self._block is None:
            reached = self._run_ticks(start, stop)
        else:
            entry, law = self._block
            ref = self.reference
            reached = entry(
                start, stop, self._head, self._tail, ref.q, ref.qd, ref.qdd, self._q, self._qd, law
            )
        self.tick = reached
        if reached < stop:
            self.diverged = True
            self.diverged_time_s = float(self.reference.t[reached])
        self.last_torque = self._torque_view.copy()

    def _tick_arrays(self) -> tuple[tuple, tuple]:
        """The arguments ``head`` of :func:`~sts_repro.task.tick._tick_head` and ``tail`` of
        :func:`~sts_repro.task.tick._tick_tail` (their docstrings), made at every reset."""
        qpos, qvel, force, ctrl, applied, bad_qacc = self._views
        human_index, human_gains, human_ref, bias, ctrl_all = self._human
        m, d = self._addresses
        if self._sensing is None:
            q_true, qd_true = self._q, self._qd
            sensing = (np.zeros(0), np.empty((2, 2, 3)), np.zeros((0, 2, 2, 3)))
        else:
            q_true, qd_true, sensing = self._q_true, self._qd_true, self._sensing
        head = (m, d, qpos, qvel, self._qpos_index, self._dof_index, q_true, qd_true, bias)
        head += (human_index, human_gains, human_ref, ctrl_all, self._q, self._qd, *sensing)
        head += (self.reference.q, self.error_bound_rad, bad_qacc, self._bad_qacc_count)
        command = self._command
        if command is None:
            command = (np.zeros(3), np.zeros(0), np.zeros((0, 2, 3)), np.zeros((2, 3)))
            command += (np.zeros((0, 2, 3)),)
        magnitude = 0.0 if self.disturbance is None else float(self.disturbance.magnitude_nm)
        tail = (m, d, ctrl, applied, self._dof_index, *command, self._disturbance_dofs)
        tail += (*self._disturbance_ticks, magnitude, self._qpos, self._qvel, self._force)
        tail += (qpos, qvel, force)
        return head, tail

    def _run_ticks(self, start: int, stop: int) -> int:
        """Ticks ``start`` to ``stop`` (exclusive) with the controller's ``torque`` called
        from Python (any :class:`~sts_repro.controllers.base.Controller`); returns the tick
        reached: ``stop``, or the tick at which the run diverged."""
        ref = self.reference
        ref_t, ref_q, ref_qd, ref_qdd = ref.t, ref.q, ref.qd, ref.qdd
        torque_fn, name = self.controller.torque, self.controller.name
        head, tail, q, qd = self._head, self._tail, self._q, self._qd
        for k in range(start, stop):
            if not _tick_head(head, k):
                return k
            torque = np.asarray(torque_fn(ref_t[k], q, qd, ref_q[k], ref_qd[k], ref_qdd[k]), float)
            if torque.shape != (2, 3):
                raise ValueError(f"controller {name!r} returned a torque of shape {torque.shape}")
            _tick_tail(torque, tail, k)
        return stop

    def measured_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the ``(2, 3)`` joint angles and velocities a controller sees now: the
        plant's state with ideal sensing (and before the first tick), else the last
        tick's sensed state."""
        if self._sensing is None or self.tick == 0:
            return self.true_joint_angles(), self._views[1][self._dof_index]
        return self._q.copy(), self._qd.copy()

    def true_joint_angles(self) -> np.ndarray:
        """The plant's ``(2, 3)`` joint angles now, rad: a new array of what
        :meth:`SitToStandPhysics.joint_angles` holds, from the loop's own view of
        ``qpos`` (the physics' named accessors cost more, once per agent step)."""
        return self._views[0][self._qpos_index]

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
