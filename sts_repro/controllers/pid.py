"""PID joint controller with conditional-integration anti-windup (the paper's benchmark).

The law, per joint (the same gains on the right and left joint of a type):

.. math::

    e = c\\,(q_{ref} - q), \\qquad \\dot e = c\\,(\\dot q_{ref} - \\dot q), \\qquad
    u = K_p\\, e + K_i \\int e\\,dt + K_d\\, \\dot e

with ``c`` the radians-to-``error_unit`` factor (``180/pi`` for degrees, 1 for
radians): the paper's Table 6 gains are Nm per degree (DESIGN.md, "Units"). The
derivative acts on the measured velocity error, not on a differentiated position, so
there is no derivative filter to tune.

Anti-windup is conditional integration (the "clamping" of Simulink's PID block): the
integrator holds its value while the unsaturated command is at or beyond the torque limit
*and* the error has the sign that would drive it further out. As soon as the error
changes sign the integral unwinds from where it stopped instead of from the large value
an unclamped integrator would have accumulated during saturation.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sts_repro.controllers import (
    ControllerConfigError,
    check_keys,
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
        # The loop works in radians; the unit conversion is folded into the gains, and
        # every constant is stored at the (2, 3) shape it meets: a numpy ufunc on arrays this
        # small costs about twice as much when it broadcasts a (3,) gain or a Python scalar.
        shape = (2, 3)

        def full(x: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(np.broadcast_to(x, shape))

        # The integrator sums the error (rad) and dt rides in the gain: K_i int e dt is
        # (K_i dt) sum e. The law's signals are stacked z = [e, sum e, de] so that the torque
        # is one dot product with the gain stack [K_p, K_i dt, K_d].
        self._gains = np.stack(
            [
                full(self._scale * self.kp),
                full(self._scale * self.ki * self.dt_s),
                full(self._scale * self.kd),
            ]
        )
        self._limits = full(self.torque_limits_nm)
        self._z = np.zeros((3, *shape))
        self._e, self._error_sum, self._ed = self._z
        self._ref = np.empty(shape)
        self._ref_d = np.empty(shape)
        self._tmp = np.empty(shape)
        self._keep = np.empty(shape, dtype=bool)

    @property
    def integral(self) -> np.ndarray:
        """(2, 3) integral of the error, rad s."""
        return self._error_sum * self.dt_s

    @classmethod
    def from_config(cls, params: Mapping[str, Any], physics: Any) -> PID:
        """Build from a ``conf/controller/pid.yaml`` mapping (see :func:`build_controller`)."""
        allowed = {"name", "error_unit", "dt_s", "anti_windup", "kp", "ki", "kd"}
        check_keys(params, allowed, "PID")
        for key in ("kp", "ki", "kd"):
            if key not in params:
                raise ControllerConfigError(f"controller.{key}: missing (PID needs kp, ki, kd)")
        return cls(
            kp=per_joint(params["kp"], "kp", "positive"),
            ki=per_joint(params["ki"], "ki", "nonnegative"),
            kd=per_joint(params["kd"], "kd", "nonnegative"),
            torque_limits_nm=per_joint(physics.torque_limits_nm(), "torque_limits_nm", "positive"),
            error_unit=params.get("error_unit", "deg"),
            dt_s=positive_scalar(params.get("dt_s", 0.001), "dt_s"),
            anti_windup=params.get("anti_windup", "clamping"),
            name=params.get("name", "pid"),
        )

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
        e, ed, tmp, ref, ref_d = self._e, self._ed, self._tmp, self._ref, self._ref_d
        ref[...] = q_ref
        ref_d[...] = qd_ref
        np.subtract(ref, q, out=e)
        np.subtract(ref_d, qd, out=ed)
        # u = K_p e + (K_i dt) sum e + K_d de
        u = np.vecdot(self._gains, self._z, axis=0)
        if self._clamp:
            # Integrate only where not (|u| >= limit and e pushing u further out), i.e. where
            # sign(e) u < limit (exact: sign(e) is -1, 0 or 1; e = 0 adds nothing anyway).
            np.sign(e, out=tmp)
            tmp *= u
            np.less(tmp, self._limits, out=self._keep)
            np.add(self._error_sum, e, out=self._error_sum, where=self._keep)
        else:
            self._error_sum += e
        return u
