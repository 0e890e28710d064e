"""Per-joint LQR on an inertia taken from the MuJoCo plant (the paper's benchmark).

Each joint type is modelled on its own as a double integrator in the error
``x = [e, de]``, ``e = c (q - q_ref)`` (``c`` converts radians to ``error_unit``):

.. math::

    J\\,\\ddot q = u \\quad\\Longrightarrow\\quad
    \\dot x = \\begin{bmatrix}0 & 1\\\\ 0 & 0\\end{bmatrix} x
            + \\begin{bmatrix}0\\\\ c/J\\end{bmatrix} u, \\qquad
    \\min_u \\int_0^\\infty Q_{pos}\\, e^2 + Q_{vel}\\, \\dot e^2 + R\\, u^2 \\; dt

and the law is pure state feedback ``u = -K x`` with ``K`` from
:func:`scipy.linalg.solve_continuous_are` (or ``solve_discrete_are`` on the zero-order-hold
model at ``dt_s``). No gravity or reference feedforward is added: the paper's LQR is a
regulator on the tracking error, and the error carries the gravity load.

The inertia ``J`` is the diagonal of the per-side closed-loop mass matrix
``M`` of :meth:`sts_repro.task.SitToStandPhysics.closed_loop_dynamics` of the controller's
model (:func:`sts_repro.controllers.controller_model`: the nominal subject's by default,
not the plant) (the symmetric
motion of both legs, the tree's ``M(q)`` projected and split over the legs; the weld does
no work along it and the seat contact is not part of it) at a design posture, by default
the plant's ``seated`` keyframe: the episode starts there and the push-up from it is the
hardest part of the rise. That model is the rigid-body one a designer knows: the trunk
and the arms rigid parts of the pelvis at the design posture's lumbar, shoulder and
elbow angles (a keyframe's, or 0 for a posture given in degrees: the trunk aligned with
the pelvis, the arms hanging), the human's servos not in it. The hip's inertia hardly
depends on the posture (pelvis and trunk turn about the hip together); the knee's and
ankle's grow towards standing. With the paper's weights in degrees the posture hardly
matters: ``K_e = sqrt(Q_pos/R)`` does not depend on ``J`` and ``Q_vel/R`` dominates
``K_de``.

Gravity stiffness is left out of the model: it changes sign over the rise (the trunk is
balanced over the hips when seated and over the feet when standing), so one
linearization would be wrong for most of the motion, and the paper's ``K_e`` exceeds it
by orders of magnitude.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numba
import numpy as np
from scipy import linalg

from sts_repro.controllers import (
    ControllerConfigError,
    controller_model,
    error_unit_scale,
    per_joint,
    positive_scalar,
    preserved_state,
    reset_to_named_keyframe,
)

DESIGN_METHODS: tuple[str, ...] = ("continuous", "discrete")


def lqr_gains(
    inertia_kgm2: np.ndarray,
    q_pos: np.ndarray,
    q_vel: np.ndarray,
    r: np.ndarray,
    *,
    unit_scale: float = 1.0,
    dt_s: float | None = None,
) -> np.ndarray:
    """LQR gains of independent double integrators ``J q'' = u``, one per joint type.

    Parameters
    ----------
    inertia_kgm2 : (n,) joint inertias ``J`` in kg m^2.
    q_pos, q_vel, r : (n,) weights on ``e^2``, ``de^2`` and ``u^2``.
    unit_scale : factor ``c`` from radians to the unit of ``e`` (``180/pi`` for degrees),
        so that ``de' = (c/J) u``.
    dt_s : if given, design the discrete-time LQR of the zero-order-hold model at this
        sample time instead of the continuous one.

    Returns
    -------
    (n, 2) gains ``[K_e, K_de]``: ``u = -(K_e e + K_de de)`` in Nm.

    Notes
    -----
    For the continuous design the Riccati equation has the closed form
    ``K_e = sqrt(Q_pos/R)``, ``K_de = sqrt(Q_vel/R + 2 (J/c) sqrt(Q_pos/R))``.
    """
    inertia = np.atleast_1d(np.asarray(inertia_kgm2, dtype=float))
    q_pos, q_vel, r = (
        np.broadcast_to(np.asarray(x, float), inertia.shape) for x in (q_pos, q_vel, r)
    )
    if np.any(~np.isfinite(inertia)) or np.any(inertia <= 0.0):
        raise ControllerConfigError(f"LQR design inertia must be finite and > 0, got {inertia}")
    gains = np.empty((inertia.size, 2))
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    for i, j in enumerate(inertia):
        b = np.array([[0.0], [unit_scale / j]])
        q = np.diag([q_pos[i], q_vel[i]])
        rr = np.array([[r[i]]])
        if dt_s is None:
            p = linalg.solve_continuous_are(a, b, q, rr)
            k = np.linalg.solve(rr, b.T @ p)
        else:
            ad = np.array([[1.0, dt_s], [0.0, 1.0]])
            bd = np.array([[0.5 * dt_s**2], [dt_s]]) * (unit_scale / j)
            p = linalg.solve_discrete_are(ad, bd, q, rr)
            k = np.linalg.solve(rr + bd.T @ p @ bd, bd.T @ p @ ad)
        gains[i] = k.ravel()
    return gains


def design_inertia(physics: Any, posture: str | np.ndarray | None) -> np.ndarray:
    """Diagonal of the per-side closed-loop mass matrix at a design posture.

    Parameters
    ----------
    physics : the plant (``closed_loop_dynamics``; ``reset_to_keyframe`` or
        ``set_posture``; ``get_state``/``set_state``/``forward``).
    posture : a keyframe name (``"seated"``, ``"standing"``), a ``(4,)`` symmetric
        posture (hip, knee, ankle, trunk) in rad, or ``None`` for the current state.

    The physics' integration state (time, ``qpos``, ``qvel``, warm start, controls) is
    restored afterwards, so designing a controller does not move the plant.
    """
    if posture is None:
        m, _ = physics.closed_loop_dynamics()
        return np.diag(np.asarray(m, dtype=float)).copy()
    with preserved_state(physics):
        if isinstance(posture, str):
            reset_to_named_keyframe(physics, posture, "design_posture")
        else:
            hip_knee_ankle_trunk = np.asarray(posture, dtype=float)
            physics.set_posture(hip_knee_ankle_trunk[:3], float(hip_knee_ankle_trunk[3]))
        m, _ = physics.closed_loop_dynamics()
        return np.diag(np.asarray(m, dtype=float)).copy()


class LQR:
    """Independent-joint LQR state feedback on the tracking error.

    .. math:: u = -K_e\\, c\\,(q - q_{ref}) - K_{de}\\, c\\,(\\dot q - \\dot q_{ref})

    Parameters
    ----------
    gains : (3, 2) ``[K_e, K_de]`` per joint type (see :func:`lqr_gains`), Nm per
        ``error_unit`` and Nm per ``error_unit``/s.
    error_unit : ``"deg"`` or ``"rad"``.
    name : controller name used in reports.
    design_inertia_kgm2 : (3,) the inertias the gains were designed on (kept for reports).
    """

    def __init__(
        self,
        gains: np.ndarray,
        *,
        error_unit: str = "deg",
        name: str = "lqr",
        design_inertia_kgm2: np.ndarray | None = None,
    ) -> None:
        self.name = name
        self.error_unit = error_unit
        self._scale = error_unit_scale(error_unit)
        self.gains = np.asarray(gains, dtype=float).reshape(3, 2)
        self.design_inertia_kgm2 = (
            None if design_inertia_kgm2 is None else np.asarray(design_inertia_kgm2, float)
        )
        # The unit folds into the gains: u = -(c K_e) e_rad - (c K_de) de_rad.
        self._gains_rad = self._scale * self.gains

    @classmethod
    def from_config(cls, params: Mapping[str, Any], physics: Any) -> LQR:
        """Build from a ``conf/controller/lqr.yaml`` node: design ``K`` on the inertia of
        the controller's model (:func:`~sts_repro.controllers.controller_model`)."""
        q_pos = per_joint(params["q_pos"], "q_pos", "positive")
        q_vel = per_joint(params["q_vel"], "q_vel", "nonnegative")
        r = per_joint(params["r"], "r", "positive")
        design = params["design"]
        if design not in DESIGN_METHODS:
            raise ControllerConfigError(
                f"controller.design={design!r}: expected one of {', '.join(DESIGN_METHODS)}"
            )
        dt_s = positive_scalar(params["dt_s"], "dt_s")
        posture = params["design_posture"]
        if isinstance(posture, Mapping):
            # The trunk defaults to aligned with the pelvis (lumbar flexion 0).
            trunk = float(posture.get("trunk", 0.0))
            posture = np.deg2rad(np.append(per_joint(posture, "design_posture"), trunk))
        elif not isinstance(posture, str):
            raise ControllerConfigError(
                f"controller.design_posture={posture!r}: expected a keyframe name or "
                "{hip, knee, ankle[, trunk]} in deg"
            )
        error_unit = params["error_unit"]
        inertia = design_inertia(controller_model(params, physics), posture)
        gains = lqr_gains(
            inertia,
            q_pos,
            q_vel,
            r,
            unit_scale=error_unit_scale(error_unit),
            dt_s=dt_s if design == "discrete" else None,
        )
        return cls(
            gains,
            error_unit=error_unit,
            name=params["name"],
            design_inertia_kgm2=inertia,
        )

    def law_arrays(self) -> tuple[np.ndarray]:
        """What :func:`_lqr_law` reads after the reference: ``(gains,)`` in radians (a
        compiled closed loop calls the law on them)."""
        return (self._gains_rad,)

    def reset(self) -> None:
        """LQR is static state feedback: nothing to reset."""

    def torque(
        self,
        time_s: float,
        q: np.ndarray,
        qd: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray,
        qdd_ref: np.ndarray,
    ) -> np.ndarray:
        """Return the ``(2, 3)`` LQR torque in Nm."""
        torque = np.empty((2, 3))
        _lqr_law(q, qd, q_ref, qd_ref, *self.law_arrays(), torque)
        return torque


@numba.njit(cache=True)
def _lqr_law(
    q: np.ndarray,
    qd: np.ndarray,
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    gains: np.ndarray,
    torque: np.ndarray,
) -> None:
    """``torque = -K_e e - K_de de`` in radians, ``gains`` ``(3, 2)`` ``[c K_e, c K_de]``."""
    for side in range(2):
        for joint in range(3):
            e = q[side, joint] - q_ref[joint]
            de = qd[side, joint] - qd_ref[joint]
            torque[side, joint] = -gains[joint, 0] * e - gains[joint, 1] * de
