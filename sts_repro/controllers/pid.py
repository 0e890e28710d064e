"""PID joint controller with conditional-integration anti-windup (the paper's benchmark).

The law, per joint (the same gains on the right and left joint of a type):

.. math::

    e = c\\,(q_{ref} - q), \\qquad \\dot e = c\\,(\\dot q_{ref} - \\dot q), \\qquad
    u = K_p\\, e + K_i \\int e\\,dt + K_d\\, \\dot e

with ``c`` the radians-to-``error_unit`` factor (``180/pi`` for degrees, 1 for
radians). The paper does not say in which unit its gains act; in radians Table 6's
gains cannot hold the body (docs/reproduction-notes.md, "Units of the gains"), so by
default they are Nm per degree. The derivative acts on the measured velocity error, not on a
differentiated position, so there is no derivative filter to tune.

Anti-windup is conditional integration (the "clamping" of Simulink's PID block): the
integrator holds its value while the unsaturated command is at or beyond the torque limit
*and* the error has the sign that would drive it further out. As soon as the error
changes sign the integral unwinds from where it stopped instead of from the large value
an unclamped integrator would have accumulated during saturation.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from sts_repro.controllers import (
    ControllerConfigError,
    error_unit_scale,
    per_joint,
    positive_scalar,
)

ANTI_WINDUP_MODES: tuple[str, ...] = ("clamping", "none")


class PID:
    """Independent-joint PID with conditional-integration anti-windup.

    Parameters
    ----------
    kp, ki, kd : (3,) gains for hip, knee, ankle in Nm per ``error_unit``, Nm per
        (``error_unit`` s) and Nm per (``error_unit``/s).
    torque_limits_nm : (3,) symmetric torque limits; the integrator clamps against them.
    error_unit : ``"deg"`` or ``"rad"``, the unit of ``e`` the gains act on.
    dt_s : control period, used to integrate the error (forward Euler).
    anti_windup : ``"clamping"`` (conditional integration) or ``"none"`` (a plain
        integrator, kept to show what anti-windup does).
    name : controller name used in reports.
    """

    def __init__(
        self,
        kp: np.ndarray,
        ki: np.ndarray,
        kd: np.ndarray,
        torque_limits_nm: np.ndarray,
        *,
        error_unit: str = "deg",
        dt_s: float = 0.001,
        anti_windup: str = "clamping",
        name: str = "pid",
    ) -> None:
        if anti_windup not in ANTI_WINDUP_MODES:
            raise ControllerConfigError(
                f"controller.anti_windup={anti_windup!r}: expected one of "
                f"{', '.join(ANTI_WINDUP_MODES)}"
            )
        self.name = name
        self.error_unit = error_unit
        self.anti_windup = anti_windup
        self.dt_s = float(dt_s)
        self._scale = error_unit_scale(error_unit)
        self.kp = np.asarray(kp, dtype=float).reshape(3)
        self.ki = np.asarray(ki, dtype=float).reshape(3)
        self.kd = np.asarray(kd, dtype=float).reshape(3)
        self.torque_limits_nm = np.asarray(torque_limits_nm, dtype=float).reshape(3)
        self._clamp = anti_windup == "clamping"
        # The law runs in radians with the unit folded into the gains, and the integrator
        # sums the error (K_i int e dt = (K_i dt) sum e): per joint type the columns
        # [c K_p, c K_i dt, c K_d, torque limit] of the table the compiled law reads.
        self._gains = np.stack(
            [
                self._scale * self.kp,
                self._scale * self.ki * self.dt_s,
                self._scale * self.kd,
                self.torque_limits_nm,
            ],
            axis=1,
        )
        self._error_sum = np.zeros((2, 3))  # rad

    @property
    def integral(self) -> np.ndarray:
        """(2, 3) integral of the error, rad s."""
        return self._error_sum * self.dt_s

    @classmethod
    def from_config(cls, params: Mapping[str, Any], physics: Any) -> PID:
        """Build from a ``conf/controller/pid.yaml`` node (see :func:`build_controller`)."""
        return cls(
            kp=per_joint(params["kp"], "kp", "positive"),
            ki=per_joint(params["ki"], "ki", "nonnegative"),
            kd=per_joint(params["kd"], "kd", "nonnegative"),
            torque_limits_nm=per_joint(physics.torque_limits_nm(), "torque_limits_nm", "positive"),
            error_unit=params["error_unit"],
            dt_s=positive_scalar(params["dt_s"], "dt_s"),
            anti_windup=params["anti_windup"],
            name=params["name"],
        )

    def law_arrays(self) -> tuple[np.ndarray, bool, np.ndarray]:
        """What :func:`_pid_law` reads after the reference: ``(gains, clamp, error_sum)``,
        the integrator advanced in place (a compiled closed loop calls the law on them)."""
        return self._gains, self._clamp, self._error_sum

    def reset(self) -> None:
        """Zero the integrator."""
        self._error_sum.fill(0.0)

    def torque(
        self,
        time_s: float,
        q: np.ndarray,
        qd: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray,
        qdd_ref: np.ndarray,
    ) -> np.ndarray:
        """Return the unsaturated ``(2, 3)`` PID torque in Nm and advance the integrator."""
        torque = np.empty((2, 3))
        _pid_law(q, qd, q_ref, qd_ref, *self.law_arrays(), torque)
        return torque


@numba.njit(cache=True)
def _pid_law(
    q: np.ndarray,
    qd: np.ndarray,
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    gains: np.ndarray,
    clamp: bool,
    error_sum: np.ndarray,
    torque: np.ndarray,
) -> None:
    """The PID law of one tick into ``torque``; advances ``error_sum`` (rad) in place.

    ``gains`` is ``(3, 4)``: per joint type ``[c K_p, c K_i dt, c K_d, tau_max]``. The
    integrator holds where ``|u| >= tau_max`` and ``e`` pushes ``u`` further out
    (conditional integration). The caller allocates ``torque``: an array made in
    compiled code costs more to return than the law costs to compute.
    """
    for side in range(2):
        for joint in range(3):
            e = q_ref[joint] - q[side, joint]
            de = qd_ref[joint] - qd[side, joint]
            kp, ki_dt, kd, limit = gains[joint]
            u = kp * e + ki_dt * error_sum[side, joint] + kd * de
            torque[side, joint] = u
            saturated = (e > 0.0 and u >= limit) or (e < 0.0 and u <= -limit)
            if not (clamp and saturated):
                error_sum[side, joint] += e
