r"""PD control with gravity compensation from the nominal model: the standard exoskeleton
baseline, as a user's controller outside the package.

Per joint, with ``e = q_ref - q`` in ``error_unit``:

.. math::

    \tau = K_p e + K_d \dot e + g(q)

``g(q)`` is the gravity torque of the *nominal* model (the designer's subject, the
``controller_model`` group), never the plant's: MuJoCo's bias torque ``qfrc_bias`` of
that model at the measured posture and zero velocity (``mj_rne``), each leg's share of
the two legs' symmetric load, as SMC's equivalent control splits it
(:meth:`sts_repro.task.SitToStandPhysics.closed_loop_dynamics`).

Run it with ``PYTHONPATH=examples`` and the config ``examples/conf/controller/pd_gravity.yaml``
(docs/controllers.md).
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from sts_repro.controllers import error_unit_scale, per_joint


class NominalDynamics:
    """Rigid-body torques of a controller's model on a scratch ``MjData`` of its own.

    Parameters
    ----------
    model : the model ``build_controller`` passes as ``model`` (a
        :class:`~sts_repro.task.SitToStandPhysics`, the nominal subject's). The human's
        joints (trunk, arms) are read from the plant the model follows, at rest.
    """

    def __init__(self, model) -> None:
        self._m = model.model.ptr
        self._d = mujoco.MjData(self._m)
        source = model.measured_plant if model.measured_plant is not None else model
        self._plant_qpos = source.data.ptr.qpos  # a view: the plant's posture, updated live
        self._qpos_index = model.qpos_index
        self._dof_index = model.dof_index
        self._out = np.zeros(self._m.nv)

    def torque_nm(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None) -> np.ndarray:
        """``(3,)`` each leg's share of ``M(q) qdd + c(q, qd) + g(q)`` (Nm) with both legs at
        ``q, qd`` (``(2, 3)`` or ``(3,)``, rad, rad/s) and, unless ``qdd`` is None,
        accelerating at ``qdd`` (rad/s^2)."""
        m, d = self._m, self._d
        d.qpos[:] = self._plant_qpos
        d.qpos[self._qpos_index] = q
        d.qvel[:] = 0.0
        d.qvel[self._dof_index] = qd
        d.qacc[:] = 0.0
        if qdd is not None:
            d.qacc[self._dof_index] = qdd
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, int(qdd is not None), self._out)
        # M(q) holds the joints' armature (the motors' reflected inertia); mj_rne does not.
        self._out += m.dof_armature * d.qacc
        return 0.5 * (self._out[self._dof_index[0]] + self._out[self._dof_index[1]])

    def gravity_nm(self, q: np.ndarray) -> np.ndarray:
        """``(3,)`` the gravity torque ``g(q)`` per leg: the bias torque at rest."""
        return self.torque_nm(q, np.zeros_like(q), None)


class PDGravity:
    """``tau = Kp e + Kd de + g(q)`` with ``g`` from the nominal model.

    Parameters
    ----------
    name : the controller's name in every artifact.
    kp, kd : ``{hip, knee, ankle}`` gains in Nm/``error_unit`` and Nm/(``error_unit``/s).
    model : the nominal model (``build_controller`` passes it).
    error_unit : ``deg`` or ``rad``, the unit the gains act on.
    """

    def __init__(
        self,
        name: str,
        kp: Mapping[str, float],
        kd: Mapping[str, float],
        model,
        error_unit: str = "deg",
    ) -> None:
        self.name = name
        self.kp = per_joint(kp, "kp", "nonnegative")
        self.kd = per_joint(kd, "kd", "nonnegative")
        self.scale = error_unit_scale(error_unit)
        self.dynamics = NominalDynamics(model)

    def reset(self) -> None:
        """Nothing to clear: the law has no state."""

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """The ``(2, 3)`` torque command, Nm."""
        e = self.scale * (q_ref - q)
        de = self.scale * (qd_ref - qd)
        return self.kp * e + self.kd * de + self.dynamics.gravity_nm(q)
