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
:meth:`sts_repro.task.SitToStandPhysics.model_dynamics` of the controller's model at the
measured state. The model is not the plant: by default it is the nominal subject's own
MuJoCo model (the ``controller_model`` group, :func:`sts_repro.controllers.controller_model`),
which knows neither the subject's body, nor the joints' friction, nor a helping human;
``smc_oracle`` (``model_source: plant``) reads the plant itself at its true state, an
upper bound.

The model is the symmetric closed-loop *tree* model: MuJoCo's ``M(q)`` and ``qfrc_bias``
(gravity, Coriolis, centrifugal) projected onto the symmetric motion of both legs and
split equally over them. It holds the trunk and the arms as the rigid-body model a
designer knows: parts of the pelvis at their measured lumbar, shoulder and elbow angles
and velocities, their accelerations unknown (zero); the human's servos are not in it. It
leaves out the seat contact and the weld constraint forces (and anything asymmetric), so
before seat-off, when the seat carries part of the body, ``u_eq`` over-estimates the
load; the switching term ``K sat(s/Phi)`` and the sliding surface have to absorb that
model error, and the trunk's motion. The same ``(M, b)`` is applied to both sides, each
side with its own error.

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

import numba
import numpy as np

from sts_repro.controllers import controller_model, error_unit_scale, per_joint


class SMC:
    """Sliding-mode controller with a boundary layer and model-based equivalent control.

    Parameters
    ----------
    lam : (3,) sliding-surface slopes ``lambda`` in 1/s.
    k : (3,) switching gains ``K`` in Nm.
    phi : (3,) boundary-layer thickness ``Phi`` in ``error_unit``/s.
    physics : the controller's model: an object with ``model_dynamics(q, qd) -> (M (3, 3),
        b (3,))`` at the measured state (or only ``closed_loop_dynamics()``, at its
        current state), per side, SI units.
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
        at_state = getattr(physics, "model_dynamics", None)
        self._dynamics = at_state or (lambda q, qd: physics.closed_loop_dynamics())
        self.lam = np.asarray(lam, dtype=float).reshape(3)
        self.k = np.asarray(k, dtype=float).reshape(3)
        self.phi = np.asarray(phi, dtype=float).reshape(3)
        # s/Phi = (c/Phi)(de + lambda e): the unit folds into one factor. Per joint type
        # the columns [lambda, K, c/Phi] of the table the compiled law reads.
        self._inv_layer = error_unit_scale(error_unit) / self.phi
        self._gains = np.stack([self.lam, self.k, self._inv_layer], axis=1)

    @classmethod
    def from_config(cls, params: Mapping[str, Any], physics: Any) -> SMC:
        """Build from a ``conf/controller/smc.yaml`` node (or ``smc_oracle.yaml``) on the
        model :func:`~sts_repro.controllers.controller_model` gives."""
        return cls(
            lam=per_joint(params["lam"], "lam", "positive"),
            k=per_joint(params["k"], "k", "positive"),
            phi=per_joint(params["phi"], "phi", "positive"),
            physics=controller_model(params, physics),
            error_unit=params["error_unit"],
            name=params["name"],
        )

    def law_arrays(self) -> tuple[np.ndarray]:
        """What :func:`_smc_law` reads after the reference besides the model's ``(M, b)``:
        ``(gains,)`` (a compiled closed loop calls the law on them, with the model terms
        of :attr:`physics` computed in compiled code)."""
        return (self._gains,)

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
        inertia, bias = self._dynamics(q, qd)
        torque = np.empty((2, 3))
        _smc_law(q, qd, q_ref, qd_ref, qdd_ref, *self.law_arrays(), inertia, bias, torque)
        return torque


@numba.njit(cache=True)
def _smc_law(
    q: np.ndarray,
    qd: np.ndarray,
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    qdd_ref: np.ndarray,
    gains: np.ndarray,
    inertia: np.ndarray,
    bias: np.ndarray,
    torque: np.ndarray,
) -> None:
    """The SMC law of one tick into ``torque``, SI units except ``s``.

    ``gains`` is ``(3, 3)``: per joint type ``[lambda, K, c / Phi]``; ``(inertia, bias)``
    is the per-side model ``(M, b)``. Per side, ``u_eq = M a + b`` with
    ``a = qdd_ref - lambda de`` and ``u = u_eq - K sat(s / Phi)``.
    """
    acceleration = np.empty(3)
    for side in range(2):
        for joint in range(3):
            lam = gains[joint, 0]
            acceleration[joint] = qdd_ref[joint] - lam * (qd[side, joint] - qd_ref[joint])
        for joint in range(3):
            lam, k, inv_layer = gains[joint]
            e = q[side, joint] - q_ref[joint]
            de = qd[side, joint] - qd_ref[joint]
            s_over_phi = min(max(inv_layer * (de + lam * e), -1.0), 1.0)
            u_eq = bias[joint]
            for other in range(3):
                u_eq += inertia[joint, other] * acceleration[other]
            torque[side, joint] = u_eq - k * s_over_phi
