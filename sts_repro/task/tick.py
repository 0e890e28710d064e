"""The compiled kernels of the 1 kHz tick (numba): the tick's state gathered with the
human's servos held, the sensed state of :class:`~sts_repro.task.sensing.Sensing`, and
the command through :class:`~sts_repro.task.actuation.Actuation` with the external joint
torques. :class:`~sts_repro.task.closed_loop.ClosedLoop` calls them; at the neutral
levels of sensing and actuation it calls only the first.

The sensed kernel calls the first: they share one module so that numba's cache, which
checks only the file of the function it compiled, recompiles both when either changes.
"""

from __future__ import annotations

import math

import numba
import numpy as np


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
