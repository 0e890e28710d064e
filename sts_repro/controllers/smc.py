r"""Boundary-layer sliding-mode control with a computed-torque equivalent control.

The paper's benchmark SMC (Sec. 4, sliding surface and switching law), per joint with
``e = q - q_ref``:

.. math::

    s = c\,(\dot e + \lambda e), \qquad
    u = u_{eq} - K\,\mathrm{sat}(s/\Phi), \qquad
    u_{eq} = M(q)\,\big(\ddot q_{ref} - \lambda \dot e\big) + b(q, \dot q)

``c`` converts radians to ``error_unit``, so ``Phi`` is in ``error_unit``/s and
``lambda`` in 1/s (unit-free). ``u_eq`` is the torque that makes ``ds/dt = 0`` on the
model; it is computed in SI units for each side from ``(M, b)`` =
:meth:`sts_repro.task.SitToStandPhysics.closed_loop_dynamics` evaluated at the current
state (the closed loop updates the physics before asking for the torque).

The model is the symmetric closed-loop *tree* model: MuJoCo's ``M(q)`` and ``qfrc_bias``
(gravity, Coriolis, centrifugal) projected onto the symmetric motion of both legs and
split equally over them. It leaves out the seat contact and the weld constraint forces
(and anything asymmetric), so before seat-off, when the seat carries part of the body,
``u_eq`` over-estimates the load; the switching term ``K sat(s/Phi)`` and the sliding
surface have to absorb that model error. The same ``(M, b)`` is applied to both sides,
each side with its own error.

Inside the layer the switching term is a rate feedback of gain ``K c / Phi`` (Nm per
rad/s). With Table 6's ``Phi`` in degrees that is about 1e4 Nm s/rad at the hip, and a
1 kHz loop stays smooth only while ``dt K c / (Phi J) < 2`` with ``J`` the joint's
effective inertia (at most the hip's ``M_jj`` of about 4 kg m^2, less in the coupled
chain): it does not, and the switching term alternates between about ``+K`` and ``-K``
from tick to tick (boundary-layer chattering at the sampling rate).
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
)


class SMC:
    """Sliding-mode controller with a boundary layer and model-based equivalent control.

    Parameters
    ----------
    lam : (3,) sliding-surface slopes ``lambda`` in 1/s.
    k : (3,) switching gains ``K`` in Nm.
    phi : (3,) boundary-layer thickness ``Phi`` in ``error_unit``/s.
    physics : object with ``closed_loop_dynamics() -> (M (3, 3), b (3,))`` for the
        current state, per side, SI units.
    error_unit : ``"deg"`` or ``"rad"``, the unit of ``s``.
    name : controller name used in reports.
    """

    def __init__(
        self,
        lam: np.ndarray,
        k: np.ndarray,
        phi: np.ndarray,
        physics: Any,
        *,
        error_unit: str = "deg",
        name: str = "smc",
    ) -> None:
        self.name = name
        self.error_unit = error_unit
        self.physics = physics
        self.lam = np.asarray(lam, dtype=float).reshape(3)
        self.k = np.asarray(k, dtype=float).reshape(3)
        self.phi = np.asarray(phi, dtype=float).reshape(3)
        # s/Phi = (c/Phi)(de + lambda e): fold the unit into one factor.
        self._inv_layer = error_unit_scale(error_unit) / self.phi
        # Hot path: constants at the (2, 3) shape they meet (a ufunc on arrays this small
        # costs about twice as much when it broadcasts a (3,) operand or a Python scalar).
        shape = (2, 3)

        def full(x: Any) -> np.ndarray:
            return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), shape))

        self._lam = full(self.lam)
        self._k = full(self.k)
        self._inv_layer_full = full(self._inv_layer)
        self._one, self._minus_one = full(1.0), full(-1.0)
        # The plant's own product [a_s, 1] [M^T; b] when it offers one (the same model).
        self._model_torque = getattr(physics, "closed_loop_torque", None)
        self._ref = np.empty(shape)
        # [e, de] stacked so that lambda e and lambda de take one product.
        self._errors = np.empty((2, *shape))
        self._e, self._ed = self._errors
        self._lam_errors = np.empty((2, *shape))
        self._lam_e, self._lam_ed = self._lam_errors
        self._lam2 = np.stack([self._lam, self._lam])
        self._s = np.empty(shape)
        self._acc = np.empty(shape)

    @classmethod
    def from_config(cls, params: Mapping[str, Any], physics: Any) -> SMC:
        """Build from ``conf/controller/smc.yaml``."""
        check_keys(params, {"name", "error_unit", "lam", "k", "phi"}, "SMC")
        for key in ("lam", "k", "phi"):
            if key not in params:
                raise ControllerConfigError(f"controller.{key}: missing (SMC needs lam, k, phi)")
        return cls(
            lam=per_joint(params["lam"], "lam", "positive"),
            k=per_joint(params["k"], "k", "positive"),
            phi=per_joint(params["phi"], "phi", "positive"),
            physics=physics,
            error_unit=params.get("error_unit", "deg"),
            name=params.get("name", "smc"),
        )

    def reset(self) -> None:
        """SMC has no internal state."""

    def sliding_variable(self, q: np.ndarray, qd: np.ndarray, q_ref, qd_ref) -> np.ndarray:
        """``s / Phi`` for the given state (``|s/Phi| <= 1`` inside the boundary layer)."""
        return self._inv_layer * ((qd - qd_ref) + self.lam * (q - q_ref))

    def torque(
        self,
        time_s: float,
        q: np.ndarray,
        qd: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray,
        qdd_ref: np.ndarray,
    ) -> np.ndarray:
        """Return the ``(2, 3)`` SMC torque in Nm."""
        e, ed, s, acc, ref = self._e, self._ed, self._s, self._acc, self._ref
        ref[...] = q_ref
        np.subtract(q, ref, out=e)
        ref[...] = qd_ref
        np.subtract(qd, ref, out=ed)
        np.multiply(self._lam2, self._errors, out=self._lam_errors)  # lambda e, lambda de
        # s/Phi, then saturate to [-1, 1].
        np.add(self._lam_e, ed, out=s)
        s *= self._inv_layer_full
        np.minimum(s, self._one, out=s)
        np.maximum(s, self._minus_one, out=s)
        # Equivalent control per side: (qdd_ref - lambda de) @ M^T + b.
        ref[...] = qdd_ref
        np.subtract(ref, self._lam_ed, out=acc)
        if self._model_torque is not None:
            u = self._model_torque(acc)
        else:
            m, b = self.physics.closed_loop_dynamics()
            u = np.dot(acc, np.asarray(m).T)
            u += b
        s *= self._k
        u -= s
        return u
