"""The ticks of a :meth:`~sts_repro.task.closed_loop.ClosedLoop.run` in one compiled call,
for the project's own controllers.

Each block is the loop of the generic path (:meth:`ClosedLoop._run_ticks
<sts_repro.task.closed_loop.ClosedLoop._run_ticks>`) with the controller's compiled law
in place of its Python ``torque``: per tick :func:`~sts_repro.task.tick._tick_head`, the
law, :func:`~sts_repro.task.tick._tick_tail`, so that Python runs once per agent step,
not once per tick. The laws are the ones the controllers' ``torque`` calls, on the
arrays their ``law_arrays()`` return; SMC's model terms are
:meth:`~sts_repro.task.physics.SitToStandPhysics.model_dynamics`' MuJoCo calls, made from
compiled code (:func:`_model_dynamics`).

A block compiles the kernels of other modules into itself, and numba's cache checks only
the file of the function it compiled; so the blocks are closures over a digest of those
modules' sources, which numba's cache key includes: editing a law recompiles its block.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np

from sts_repro.controllers import lqr, pid, rbf_mfac, replay, smc
from sts_repro.controllers.lqr import LQR, _lqr_law
from sts_repro.controllers.pid import PID, _pid_law
from sts_repro.controllers.rbf_mfac import RBFMFAC, _rbf_mfac_law
from sts_repro.controllers.replay import Replay, _replay_law
from sts_repro.controllers.smc import SMC, _smc_law
from sts_repro.task import mujoco_c, physics, tick
from sts_repro.task.mujoco_c import address, mj_full_m, mj_fwd_position, mj_fwd_velocity
from sts_repro.task.physics import SitToStandPhysics, _set_measured_state, _symmetric_dynamics
from sts_repro.task.tick import _tick_head, _tick_tail

_COMPILED_INTO_BLOCKS = (tick, mujoco_c, physics, pid, lqr, smc, rbf_mfac, replay)
"""The modules whose kernels the blocks compile into themselves."""
_DIGEST = hashlib.sha256(
    b"".join(Path(module.__file__).read_bytes() for module in _COMPILED_INTO_BLOCKS)
).hexdigest()


@numba.njit(cache=True)
def _model_dynamics(
    model: tuple, q: np.ndarray, qd: np.ndarray, inertia: np.ndarray, bias: np.ndarray
) -> None:
    """:meth:`~sts_repro.task.physics.SitToStandPhysics.model_dynamics` into ``inertia``,
    ``bias``: ``model`` = ``(m, d, follows, qpos, qvel, plant_qpos, plant_qvel,
    qpos_index, dof_index, mass_matrix, qfrc_bias, qfrc_passive)`` of the controller's
    model (:func:`_smc_model`)."""
    (m, d, follows, qpos, qvel, plant_qpos, plant_qvel, qpos_index, dof_index) = model[:9]
    (mass_matrix, qfrc_bias, qfrc_passive) = model[9:]
    if follows:
        _set_measured_state(plant_qpos, plant_qvel, q, qd, qpos_index, dof_index, qpos, qvel)
        mj_fwd_position(m, d)
        mj_fwd_velocity(m, d)
    mj_full_m(m, d, mass_matrix.ctypes.data)
    _symmetric_dynamics(mass_matrix, qfrc_bias, qfrc_passive, dof_index, inertia, bias)


def _blocks(digest: str) -> dict[type, Callable[..., int]]:
    """The compiled block of each controller class: ``block(start, stop, head, tail,
    ref_q, ref_qd, ref_qdd, q, qd, *law)`` runs ticks ``start`` to ``stop`` and returns
    the tick reached (``stop``, or the tick at which the run diverged)."""

    @numba.njit(cache=True)
    def pid_block(start, stop, head, tail, ref_q, ref_qd, ref_qdd, q, qd, *law):
        digest  # noqa: B018 (in the cache key)
        gains, clamp, error_sum = law
        torque = np.empty((2, 3))
        for k in range(start, stop):
            if not _tick_head(head, k):
                return k
            _pid_law(q, qd, ref_q[k], ref_qd[k], gains, clamp, error_sum, torque)
            _tick_tail(torque, tail, k)
        return stop

    @numba.njit(cache=True)
    def lqr_block(start, stop, head, tail, ref_q, ref_qd, ref_qdd, q, qd, *law):
        digest  # noqa: B018
        (gains,) = law
        torque = np.empty((2, 3))
        for k in range(start, stop):
            if not _tick_head(head, k):
                return k
            _lqr_law(q, qd, ref_q[k], ref_qd[k], gains, torque)
            _tick_tail(torque, tail, k)
        return stop

    @numba.njit(cache=True)
    def smc_block(start, stop, head, tail, ref_q, ref_qd, ref_qdd, q, qd, *law):
        digest  # noqa: B018
        gains, model = law
        torque, inertia, bias = np.empty((2, 3)), np.empty((3, 3)), np.empty(3)
        for k in range(start, stop):
            if not _tick_head(head, k):
                return k
            _model_dynamics(model, q, qd, inertia, bias)
            _smc_law(q, qd, ref_q[k], ref_qd[k], ref_qdd[k], gains, inertia, bias, torque)
            _tick_tail(torque, tail, k)
        return stop

    @numba.njit(cache=True)
    def rbf_mfac_block(start, stop, head, tail, ref_q, ref_qd, ref_qdd, q, qd, *law):
        digest  # noqa: B018
        (table, gain_scale, printed_sign, centres, input_factor, neg_inv_2s2) = law[:6]
        (weights, f_hat, h_sq, trace_f_hat, trace_h_sq, trace_tick) = law[6:]
        torque = np.empty((2, 3))
        for k in range(start, stop):
            if not _tick_head(head, k):
                return k
            i = trace_tick[0]
            f_out, h_out = f_hat, h_sq
            if i < trace_f_hat.shape[0]:
                f_out, h_out = trace_f_hat[i], trace_h_sq[i]
                trace_tick[0] = i + 1
            _rbf_mfac_law(
                q, qd, ref_q[k], ref_qd[k], ref_qdd[k], table, gain_scale, printed_sign,
                centres, input_factor, neg_inv_2s2, weights, torque, f_out, h_out,
            )  # fmt: skip
            _tick_tail(torque, tail, k)
        return stop

    @numba.njit(cache=True)
    def replay_block(start, stop, head, tail, ref_q, ref_qd, ref_qdd, q, qd, *law):
        digest  # noqa: B018
        recorded, calls = law
        torque = np.empty((2, 3))
        for k in range(start, stop):
            if not _tick_head(head, k):
                return k
            _replay_law(recorded, calls, torque)
            _tick_tail(torque, tail, k)
        return stop

    blocks = {PID: pid_block, LQR: lqr_block, SMC: smc_block, RBFMFAC: rbf_mfac_block}
    return {**blocks, Replay: replay_block}


_BLOCKS = _blocks(_DIGEST)


def _smc_model(model: Any) -> tuple | None:
    """The arguments of :func:`_model_dynamics` for an SMC's model, or ``None`` when the
    model is not a :class:`~sts_repro.task.physics.SitToStandPhysics` (its Python
    ``model_dynamics`` is then called)."""
    if type(model) is not SitToStandPhysics:
        return None
    raw = model.data.ptr
    follows = model.measured_plant is not None
    if follows:
        _, _, qpos, qvel, plant_qpos, plant_qvel = model._follow
    else:
        qpos = qvel = plant_qpos = plant_qvel = raw.qpos
    m, d = address(model.model.ptr), address(raw)
    mass_matrix = np.zeros((model.model.nv, model.model.nv))
    state = (qpos, qvel, plant_qpos, plant_qvel, model.qpos_index, model.dof_index)
    return (m, d, follows, *state, mass_matrix, raw.qfrc_bias, raw.qfrc_passive)


def compiled_block(controller: Any) -> tuple[Callable[..., int], tuple] | None:
    """The compiled block of ``controller``'s class and the arguments of its law after
    the state (``law_arrays()``, SMC's model), or ``None`` for a controller the closed
    loop must call from Python: any class but the project's own (a subclass too: it may
    change ``torque``), or an SMC on a model that is not the plant's kind."""
    block = _BLOCKS.get(type(controller))
    if block is None:
        return None
    law = controller.law_arrays()
    if type(controller) is SMC:
        model = _smc_model(controller.physics)
        if model is None:
            return None
        law = (*law, model)
    return block, law


def block_entry(block: Any, state: tuple, law: tuple) -> Callable[..., int]:
    """``block``'s compiled code for the types of its arguments, ``state`` = ``(head,
    tail, ref_q, ref_qd, ref_qdd, q, qd)`` and ``law`` (compiled on first use):
    ``entry(start, stop, *state, law)`` runs the block for arguments of those types, the
    law as the one tuple every block takes (``*law``).

    A call through numba's dispatcher resolves the types of a block's fifty-odd arguments
    every time: 30 us, against 4 us for the compiled entry, and the proposed controller's
    closed loop calls its block once per 20-tick agent step (1.3 us per tick of its 13).
    The closed loop takes the entry at every reset, where it makes the arguments.
    """
    block(0, 0, *state, *law)  # no ticks: compiles the block for these types
    return block.overloads[tuple(block.typeof_pyval(a) for a in (0, 0, *state, law))].entry_point
