"""Raw MuJoCo rates: ``mj_step`` of the plant with constant controls, from a held posture.

The reference rates ("raw") every closed loop is compared with: ``mujoco.mj_step`` on the
plant with constant controls, from a posture held by a stiff PD for ``settle_s`` and then
left to the frozen torques, restarted every ``chunk_steps`` so that the posture does not
drift away from the one measured. ``seated`` is where every episode starts and spends its
first seconds, with the seat contact active; ``standing`` has no contact. Two loops are
timed: a Python loop of single ``mj_step(m, d)`` calls, and ``mj_step(m, d, nstep)`` in
C. The C loop is the physical limit; the Python loop is the best any per-tick Python
controller can reach, since the closed loop must return to Python every tick.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from sts_repro.bench.settings import CLOCKS, BenchSettings
from sts_repro.task import SitToStandPhysics

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass(frozen=True)
class HeldPosture:
    """A settled state and the constant torques that hold it (the raw benchmark's start)."""

    keyframe: str
    state: np.ndarray
    ctrl: np.ndarray
    contacts: int


def held_posture(
    physics: SitToStandPhysics, keyframe: str, settle_s: float = 1.0, kp: float = 3000.0
) -> HeldPosture:
    """Settle ``keyframe`` under a stiff joint PD for ``settle_s`` and freeze its torques.

    The PD (``kp`` Nm/rad, ``kp/10`` Nm s/rad) on the legs and the trunk (the arms on the
    human's own servos) pushes the thighs onto the seat when seated;
    the torques it applies at the end hold the posture (they balance gravity and contact)
    and are what the raw benchmark applies as constant controls.
    """
    m, d = physics.model.ptr, physics.data.ptr
    physics.reset_to_keyframe(keyframe)
    target = physics.joint_angles().copy()
    trunk_target, trunk = physics.trunk_angle(), physics.trunk_actuator_index
    # The arms by the human's own servos (too light for the stiff PD at 1 kHz).
    arm_qpos, arm_dof = physics.human_qpos_index[1:], physics.human_dof_index[1:]
    arm_target, arm = d.qpos[arm_qpos].copy(), physics.human_actuator_index[1:]
    arm_k, arm_b = physics.human_servo_gains[1:].T
    ctrl = d.ctrl[:6].reshape(2, 3)
    for _ in range(round(settle_s / physics.timestep())):
        mujoco.mj_step1(m, d)
        ctrl[...] = kp * (target - physics.joint_angles()) - 0.1 * kp * physics.joint_velocities()
        d.ctrl[trunk] = (
            kp * (trunk_target - physics.trunk_angle()) - 0.1 * kp * d.qvel[physics.trunk_dof_index]
        )
        d.ctrl[arm] = (
            arm_k * (arm_target - d.qpos[arm_qpos]) - arm_b * d.qvel[arm_dof] + d.qfrc_bias[arm_dof]
        )
        mujoco.mj_step2(m, d)
    state = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, state, _STATE)
    return HeldPosture(keyframe, state, d.actuator_force.copy(), int(d.ncon))


def raw_step_rate(
    physics: SitToStandPhysics,
    posture: HeldPosture,
    n_steps: int,
    chunk: int,
    python_loop: bool,
    clock: Callable[[], float] = time.process_time,
) -> tuple[float, float]:
    """Steps per second of ``mj_step`` with ``posture.ctrl`` held constant, and the mean
    number of contacts at the end of each chunk.

    ``python_loop``: one ``mj_step(m, d)`` call per step from Python; otherwise
    ``mj_step(m, d, chunk)`` runs the chunk in C.
    """
    m, d = physics.model.ptr, physics.data.ptr
    step = mujoco.mj_step
    elapsed, contacts = 0.0, []
    for _ in range(n_steps // chunk):
        mujoco.mj_setState(m, d, posture.state, _STATE)
        d.ctrl[:] = posture.ctrl
        d.qacc_warmstart[:] = 0.0
        if python_loop:
            t0 = clock()
            for _ in range(chunk):
                step(m, d)
            elapsed += clock() - t0
        else:
            t0 = clock()
            step(m, d, chunk)
            elapsed += clock() - t0
        contacts.append(d.ncon)
    return n_steps / elapsed, float(np.mean(contacts))


def raw_benchmark(
    physics: SitToStandPhysics, postures: Mapping[str, HeldPosture], settings: BenchSettings
) -> dict[str, dict[str, Any]]:
    """Median raw rates of both loops at every posture (one warm-up chunk first).

    Returns
    -------
    ``{posture: {"python_loop_steps_per_s", "c_loop_steps_per_s", "mean_contacts",
    "seat_contact"}}``
    """
    clock = CLOCKS[settings.clock]
    table = {}
    for key, posture in postures.items():
        rows: dict[str, list[float]] = {"python_loop": [], "c_loop": [], "contacts": []}
        raw_step_rate(physics, posture, settings.chunk_steps, settings.chunk_steps, True, clock)
        for _ in range(settings.repeats):
            for loop, python in (("python_loop", True), ("c_loop", False)):
                rate, contacts = raw_step_rate(
                    physics, posture, settings.raw_steps, settings.chunk_steps, python, clock
                )
                rows[loop].append(rate)
                rows["contacts"].append(contacts)
        table[key] = {
            "python_loop_steps_per_s": float(statistics.median(rows["python_loop"])),
            "c_loop_steps_per_s": float(statistics.median(rows["c_loop"])),
            "mean_contacts": float(np.mean(rows["contacts"])),
            "seat_contact": posture.contacts > 0,
        }
    return table
