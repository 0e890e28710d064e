"""The reference on the plant: where the seat lets go, balance, and the seat's verdict.

The plant starts seated at the reference's first sample. From seat-off on, or from where
the plant's hips leave the seat if that comes first (the seat carries nothing then),
:func:`static_check` holds every sample as a posture at rest: how far the whole-body
centre of mass leaves the feet and the torques each posture needs, ``b(q)`` of
:meth:`~sts_repro.task.SitToStandPhysics.closed_loop_dynamics` at zero velocity (per
side, gravity only), and the trunk's; and, by inverse dynamics of the motion itself,
where the ground reaction acts: the centre of pressure of the feet against their soles
(:func:`sts_repro.ground.reference_centre_of_pressure`).

:func:`seat_contradiction` compares the reference's seat-off (the hip peak, where the
seat carries nothing) with where the plant's hips leave the seat: a reference that asks
the hips to rise while the plant's seat still holds them is refused (a recording whose
segment lengths or foot pitch differ from the plant's); :class:`Balance` is a rise's
balance verdict from its centre of pressure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sts_repro.ground import CentreOfPressure, reference_centre_of_pressure
from sts_repro.joints import JOINTS
from sts_repro.reference.trajectory import Reference


@dataclass(frozen=True)
class StaticCheck:
    """The reference held as postures on the plant, from when the seat carries nothing."""

    com_outside_feet_m: float  # largest distance of the COM outside [heel, toe] (0 inside)
    com_from_ankle_m: float  # largest |COM x - ankle x|
    com_x_range_m: tuple[float, float]
    support_x_m: tuple[float, float]
    static_torque_nm: np.ndarray  # (3,) max |b| per joint, per side
    static_torque_time_s: np.ndarray  # (3,) when it occurs
    torque_limit_nm: np.ndarray  # (3,)
    trunk_torque_nm: float  # max |b| at the lumbar joint: the trunk servo's gravity support
    cop: CentreOfPressure  # by inverse dynamics of the motion
    feet_only_from_s: float  # the check's start: seat-off or the hips' lift-off, if earlier
    hips_leave_seat_s: float | None  # the seat contacts first above the seat top (None: never)

    def as_dict(self) -> dict[str, Any]:
        return {
            "cop_outside_s": self.cop.seconds_outside,
            "cop_outside_max_m": self.cop.max_distance_outside_m,
            "cop_x_range_m": [float(np.nanmin(self.cop.x)), float(np.nanmax(self.cop.x))],
            "trunk_static_torque_nm": self.trunk_torque_nm,
            "feet_only_from_s": self.feet_only_from_s,
            "hips_leave_seat_s": self.hips_leave_seat_s,
            "com_outside_feet_m": self.com_outside_feet_m,
            "com_from_ankle_m": self.com_from_ankle_m,
            "com_x_range_m": list(self.com_x_range_m),
            "support_x_m": list(self.support_x_m),
            "static_torque_nm": dict(zip(JOINTS, self.static_torque_nm.tolist(), strict=True)),
            "static_torque_time_s": dict(
                zip(JOINTS, self.static_torque_time_s.tolist(), strict=True)
            ),
            "torque_limit_nm": dict(zip(JOINTS, self.torque_limit_nm.tolist(), strict=True)),
        }


# How far above the seat top the thigh contacts must be for the seat to carry nothing, m.
# MuJoCo's default contact margin is 0, so any gap means no seat force.
SEAT_CLEARANCE_M = 1e-3


def hips_leave_seat_index(
    physics, ref: Reference, clearance_m: float = SEAT_CLEARANCE_M
) -> int | None:
    """First sample at which both thigh contacts are ``clearance_m`` above the seat top.

    The phase rule puts seat-off at the hip's peak flexion. Where the reference's knee and
    ankle change while the hips are still on the seat (a recording whose segment lengths
    or foot pitch differ from the plant's), they lift the plant's hips off the seat
    before that: from then on the feet carry the whole body, and the check must start
    there. None when the contacts never clear the seat.
    """
    model, data = physics.model, physics.named.data
    top_z = float(data.geom_xpos["seat"][2] + model.geom_size[model.name2id("seat", "geom")][2])
    radius = np.array(
        [model.geom_size[model.name2id(f"seat_contact_{s}", "geom")][0] for s in ("l", "r")]
    )
    for i in range(len(ref)):
        physics.set_posture(ref.q[i], ref.trunk_q[i], ref.arm_q[i])
        bottoms = np.array([data.geom_xpos[f"seat_contact_{s}"][2] for s in ("l", "r")]) - radius
        if bottoms.min() > top_z + clearance_m:
            return i
    return None


def static_check(physics, ref: Reference, seat_off_index: int) -> StaticCheck:
    """Centre of mass, static joint torques and the centre of pressure of every sample
    from seat-off on, or from where the hips leave the seat if that comes first (see
    :func:`hips_leave_seat_index`)."""
    heel, toe = (float(v) for v in physics.support_x_range())
    lift_off = hips_leave_seat_index(physics, ref)
    start = seat_off_index if lift_off is None else min(seat_off_index, lift_off)
    idx = np.arange(start, len(ref))
    com_x = np.empty(idx.size)
    ankle_x = np.empty(idx.size)
    torque = np.empty((idx.size, 3))
    trunk_torque = np.empty(idx.size)
    ankle_anchor = physics.named.data.xanchor
    bias = physics.data.qfrc_bias
    for n, i in enumerate(idx):
        physics.set_posture(ref.q[i], ref.trunk_q[i], ref.arm_q[i])  # at rest: b is gravity
        com_x[n] = physics.center_of_mass()[0]
        ankle_x[n] = ankle_anchor["ankle_l"][0]
        torque[n] = physics.closed_loop_dynamics()[1]
        trunk_torque[n] = bias[physics.trunk_dof_index]
    outside = np.maximum(0.0, np.maximum(heel - com_x, com_x - toe))
    peak = np.argmax(np.abs(torque), axis=0)
    qpos, qvel, qacc = physics.reference_states(ref)
    after = slice(start, None)
    cop = reference_centre_of_pressure(
        physics.model.ptr, ref.t[after], qpos[after], qvel[after], qacc[after]
    )
    return StaticCheck(
        com_outside_feet_m=float(outside.max()),
        com_from_ankle_m=float(np.max(np.abs(com_x - ankle_x))),
        com_x_range_m=(float(com_x.min()), float(com_x.max())),
        support_x_m=(heel, toe),
        static_torque_nm=np.abs(torque[peak, np.arange(3)]),
        static_torque_time_s=ref.t[idx[peak]],
        torque_limit_nm=np.asarray(physics.torque_limits_nm(), dtype=float),
        trunk_torque_nm=float(np.abs(trunk_torque).max()),
        cop=cop,
        feet_only_from_s=float(ref.t[start]),
        hips_leave_seat_s=None if lift_off is None else float(ref.t[lift_off]),
    )


def seat_contradiction(check: StaticCheck, seat_off_s: float, max_lag_s: float) -> str | None:
    """Why the plant's seat contradicts the reference, or None: its hips must leave the
    seat no later than ``max_lag_s`` after the reference's seat-off ``seat_off_s`` (s)."""
    lifted = check.hips_leave_seat_s
    if lifted is not None and lifted - seat_off_s <= max_lag_s:
        return None
    where = "never leave it" if lifted is None else f"leave it only at {lifted:.2f} s"
    return (
        f"the reference's seat carries nothing from its seat-off at {seat_off_s:.2f} s, "
        f"but the plant's hips {where} (more than {max_lag_s:g} s later)"
    )


@dataclass(frozen=True)
class Balance:
    """A reference's balance by inverse dynamics, from where the seat carries nothing.

    Balanceable: the feet's centre of pressure stays inside the soles throughout.
    """

    cop_outside_s: float  # time the COP spends outside the soles, s
    cop_outside_max_m: float  # its worst excursion beyond them, m
    com_behind_heel_m: float  # how far the static COM gets behind the heel (0: never), m

    @classmethod
    def of(cls, check: StaticCheck) -> Balance:
        return cls(
            cop_outside_s=check.cop.seconds_outside,
            cop_outside_max_m=check.cop.max_distance_outside_m,
            com_behind_heel_m=max(0.0, check.support_x_m[0] - check.com_x_range_m[0]),
        )

    @property
    def balanceable(self) -> bool:
        return self.cop_outside_s == 0.0
