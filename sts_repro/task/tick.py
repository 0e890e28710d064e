"""The compiled kernels of the 1 kHz tick (numba): the tick's state gathered with the
human's servos held, the sensed state of :class:`~sts_repro.task.sensing.Sensing`, and
the command through :class:`~sts_repro.task.actuation.Actuation` with the external joint
torques; around the controller's law, :func:`_tick_head` (``mj_step1``, the state, the
divergence check) and :func:`_tick_tail` (the command, ``mj_step2``, the record), which
:class:`~sts_repro.task.closed_loop.ClosedLoop` calls from Python for any controller
and :mod:`sts_repro.task.block` from compiled code for its own.

The kernels call one another: they share one module so that numba's cache, which checks
only the file of the function it compiled, recompiles all when one changes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sts_repro.task.mujoco_c import mj_step1, mj_step2

DIVERGENCE_CHECK_TICKS = 10
"""Ticks between divergence checks of the closed loop (10 ms at 1 kHz)."""


@numba.njit(cache=True)
def _gather_state_and_hold_human(
    qpos: np.ndarray,
    qvel: np.ndarray,
    qpos_index: np.ndarray,
    dof_index: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    bias: np.ndarray,
    human_index: np.ndarray,
    human_gains: np.ndarray,
    human_ref: np.ndarray,
    tick: int,
    ctrl: np.ndarray,
) -> None:
    """The tick's state and the human's servos, in one call (every tick).

    ``q[...] = qpos[qpos_index]`` and ``qd[...] = qvel[dof_index]`` without the
    temporaries of fancy indexing; then the servo of :mod:`sts_repro.task.human` into each human
    joint's actuator ``ctrl``, with ``human_index`` ``(k, 3)`` = (qpos address, dof
    address, actuator) of each human joint, ``human_gains`` ``(k, 2)`` = (K, B) and
    ``human_ref[tick]`` ``(k, 2)`` = the reference's angle and velocity of each.
    """
    for side in range(2):
        for joint in range(3):
            q[side, joint] = qpos[qpos_index[side, joint]]
            qd[side, joint] = qvel[dof_index[side, joint]]
    for j in range(human_index.shape[0]):
        dof = human_index[j, 1]
        ctrl[human_index[j, 2]] = (
            human_gains[j, 0] * (human_ref[tick, j, 0] - qpos[human_index[j, 0]])
            + human_gains[j, 1] * (human_ref[tick, j, 1] - qvel[dof])
            + bias[dof]
        )


@numba.njit(cache=True)
def _gather_sensed_state_and_hold_human(
    qpos: np.ndarray,
    qvel: np.ndarray,
    qpos_index: np.ndarray,
    dof_index: np.ndarray,
    q_true: np.ndarray,
    qd_true: np.ndarray,
    bias: np.ndarray,
    human_index: np.ndarray,
    human_gains: np.ndarray,
    human_ref: np.ndarray,
    tick: int,
    ctrl: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    params: np.ndarray,
    state: np.ndarray,
    noise: np.ndarray,
) -> None:
    """:func:`_gather_state_and_hold_human` into ``q_true, qd_true``, then the sensed
    state of :class:`~sts_repro.task.sensing.Sensing` into ``q, qd``.

    ``params`` = (quantum ``2 pi / counts`` in rad or 0 for none, 1 for the difference
    velocity, the low-pass ``alpha``, dt s); ``state`` ``(2, 2, 3)`` = (the last sensed
    angle, NaN before the first sample; the filtered difference velocity); ``noise``
    ``(n_ticks, 2, 2, 3)`` the tick's (angle, velocity) noise in rad and rad/s, or empty.
    """
    _gather_state_and_hold_human(
        qpos,
        qvel,
        qpos_index,
        dof_index,
        q_true,
        qd_true,
        bias,
        human_index,
        human_gains,
        human_ref,
        tick,
        ctrl,
    )
    quantum, difference, alpha, dt = params[0], params[1] > 0.0, params[2], params[3]
    noisy = noise.shape[0] > 0
    for side in range(2):
        for joint in range(3):
            angle = q_true[side, joint]
            if quantum > 0.0:
                angle = quantum * math.floor(angle / quantum + 0.5)
            if noisy:
                angle += noise[tick, 0, side, joint]
            if difference:
                last = state[0, side, joint]
                rate = 0.0 if math.isnan(last) else (angle - last) / dt
                state[0, side, joint] = angle
                velocity = state[1, side, joint] + alpha * (rate - state[1, side, joint])
                state[1, side, joint] = velocity
            else:
                velocity = qd_true[side, joint]
            if noisy:
                velocity += noise[tick, 1, side, joint]
            q[side, joint] = angle
            qd[side, joint] = velocity


@numba.njit(cache=True)
def _command(
    torque: np.ndarray,
    ctrl: np.ndarray,
    applied: np.ndarray,
    dof_index: np.ndarray,
    limits: np.ndarray,
    params: np.ndarray,
    delay_buffer: np.ndarray,
    lag_state: np.ndarray,
    external: np.ndarray,
    tick: int,
) -> None:
    """The tick's controller command through :class:`~sts_repro.task.actuation.Actuation`
    into ``ctrl`` ``(2, 3)``, and the tick's external joint torques
    (:class:`~sts_repro.task.human.HumanAssist`, the disturbance) into ``qfrc_applied``.

    The command is clipped to ``+-limits`` (per joint type), swapped with the ring
    buffer's slot ``tick % d`` (which holds the command of tick ``tick - d``; none when
    ``d = 0``), and passed through the first-order lag ``params`` = (alpha, 1 when it
    acts) with state ``lag_state``. ``external`` ``(n_ticks, 2, 3)``, or empty for none.
    """
    delay = delay_buffer.shape[0]
    alpha, lagged = params[0], params[1] > 0.0
    for side in range(2):
        for joint in range(3):
            u = min(max(torque[side, joint], -limits[joint]), limits[joint])
            if delay > 0:
                slot = tick % delay
                commanded = u
                u = delay_buffer[slot, side, joint]
                delay_buffer[slot, side, joint] = commanded
            if lagged:
                u = lag_state[side, joint] + alpha * (u - lag_state[side, joint])
                lag_state[side, joint] = u
            ctrl[side, joint] = u
    if external.shape[0] > 0:
        for side in range(2):
            for joint in range(3):
                applied[dof_index[side, joint]] = external[tick, side, joint]


@numba.njit(cache=True)
def _tick_head(head: tuple, tick: int) -> bool:
    """``mj_step1``, the tick's state (:func:`_gather_state_and_hold_human`, then with
    sensing :func:`_gather_sensed_state_and_hold_human`) and, every
    :data:`DIVERGENCE_CHECK_TICKS` ticks, the divergence check; False when it fails.

    ``head`` = ``(m, d, qpos, qvel, qpos_index, dof_index, q_true, qd_true, bias,
    human_index, human_gains, human_ref, ctrl, q, qd, sensing, sensing_state, noise,
    ref_q, bound, bad_qacc, bad_qacc_count)``: ``m, d`` the ``mjModel*``, ``mjData*``;
    the gathers' arguments, with ``sensing`` empty for ideal sensing (then ``q_true``
    is ``q``); the reference's ``(N, 3)`` angles; the error bound, rad; MuJoCo's
    bad-acceleration warning count ``(1,)`` and its value at the episode's start. The
    check fails when a true joint angle is further than ``bound`` from the reference
    (or NaN) or MuJoCo has reset a bad acceleration since the start.
    """
    (m, d, qpos, qvel, qpos_index, dof_index, q_true, qd_true, bias) = head[:9]
    (human_index, human_gains, human_ref, ctrl, q, qd, sensing, sensing_state) = head[9:17]
    (noise, ref_q, bound, bad_qacc, bad_qacc_count) = head[17:]
    mj_step1(m, d)
    if sensing.shape[0] == 0:
        _gather_state_and_hold_human(
            qpos,
            qvel,
            qpos_index,
            dof_index,
            q_true,
            qd_true,
            bias,
            human_index,
            human_gains,
            human_ref,
            tick,
            ctrl,
        )
    else:
        _gather_sensed_state_and_hold_human(
            qpos,
            qvel,
            qpos_index,
            dof_index,
            q_true,
            qd_true,
            bias,
            human_index,
            human_gains,
            human_ref,
            tick,
            ctrl,
            q,
            qd,
            sensing,
            sensing_state,
            noise,
        )
    if tick % DIVERGENCE_CHECK_TICKS != 0:
        return True
    if bad_qacc[0] != bad_qacc_count:
        return False
    for side in range(2):
        for joint in range(3):
            if not abs(q_true[side, joint] - ref_q[tick, joint]) <= bound:
                return False
    return True


@numba.njit(cache=True)
def _tick_tail(torque: np.ndarray, tail: tuple, tick: int) -> None:
    """The controller's ``(2, 3)`` ``torque`` into ``ctrl``, ``mj_step2``, the record.

    ``tail`` = ``(m, d, ctrl, applied, dof_index, limits, command, delay_buffer,
    lag_state, external, disturbance_dofs, on_tick, off_tick, magnitude, log_qpos,
    log_qvel, log_force, qpos, qvel, force)``. With ``command`` empty (ideal actuation,
    a passive human) ``ctrl`` is the torque (MuJoCo clamps it to the actuators' range)
    and the disturbance's ``magnitude`` goes into ``applied[disturbance_dofs]`` at
    ``on_tick`` and out at ``off_tick`` (-1 for none); else :func:`_command` with
    ``command`` its ``params``. After ``mj_step2`` the new ``qpos``, ``qvel`` and
    ``force`` go to row ``tick + 1`` of the logs (empty when not recording).
    """
    (m, d, ctrl, applied, dof_index, limits, command, delay_buffer, lag_state) = tail[:9]
    (external, disturbance_dofs, on_tick, off_tick, magnitude) = tail[9:14]
    (log_qpos, log_qvel, log_force, qpos, qvel, force) = tail[14:]
    if command.shape[0] == 0:
        for side in range(2):
            for joint in range(3):
                ctrl[side, joint] = torque[side, joint]
        if tick == on_tick:
            for dof in disturbance_dofs:
                applied[dof] = magnitude
        elif tick == off_tick:
            for dof in disturbance_dofs:
                applied[dof] = 0.0
    else:
        _command(
            torque,
            ctrl,
            applied,
            dof_index,
            limits,
            command,
            delay_buffer,
            lag_state,
            external,
            tick,
        )
    mj_step2(m, d)
    if log_qpos.shape[0] > 0:
        log_qpos[tick + 1] = qpos
        log_qvel[tick + 1] = qvel
        log_force[tick + 1] = force
