"""The dm-control Physics of the human-exoskeleton plant: its named accessors, the
uncertainty models it carries, and the model terms the model-based controllers read.

:meth:`SitToStandPhysics.step` hands each tick to the attached
:class:`~sts_repro.task.closed_loop.ClosedLoop`: dm-control's own substepping
(``n_sub_steps``) runs in C with ``ctrl`` and ``qfrc_applied`` frozen.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import mujoco
import numba
import numpy as np
from dm_control import mujoco as dm_mujoco

from sts_repro.joints import ACTUATED_JOINTS
from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.model.builder import HUMAN_HINGES, HUMAN_JOINTS, model_xml, servo_name
from sts_repro.task.actuation import Actuation
from sts_repro.task.human import HumanAssist, _human_servo_gains
from sts_repro.task.sensing import Sensing

if TYPE_CHECKING:
    from sts_repro.reference.trajectory import Reference
    from sts_repro.task.closed_loop import ClosedLoop

_NO_CONSTRAINTS = mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_CONTACT
MODEL_SOURCES: tuple[str, ...] = ("nominal", "plant")
"""``controller_model.source``: the nominal subject's model, or the plant itself."""


@numba.njit(cache=True)
def _symmetric_dynamics(
    mass_matrix: np.ndarray,
    bias: np.ndarray,
    passive: np.ndarray,
    dof_index: np.ndarray,
    inertia: np.ndarray,
    bias_torque: np.ndarray,
) -> None:
    """Per-side ``(M_s / 2, b_s / 2)`` of :meth:`SitToStandPhysics.closed_loop_dynamics`
    into ``(inertia, bias_torque)``.

    ``M_s = P^T M P`` and ``b_s = P^T (qfrc_bias - qfrc_passive)`` with ``P`` the 0/1 map
    from a symmetric joint motion to the dofs ``dof_index`` (2 sides x 3 joints) of both
    legs: entry ``(i, j)`` sums the four entries of ``M`` between the two legs' dofs of
    joint types ``i`` and ``j``.
    """
    inertia[...] = 0.0
    bias_torque[...] = 0.0
    for i in range(3):
        for side in range(2):
            row = dof_index[side, i]
            bias_torque[i] += 0.5 * (bias[row] - passive[row])
            for j in range(3):
                for other in range(2):
                    inertia[i, j] += 0.5 * mass_matrix[row, dof_index[other, j]]


@numba.njit(cache=True)
def _set_measured_state(
    plant_qpos: np.ndarray,
    plant_qvel: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qpos_index: np.ndarray,
    dof_index: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
) -> None:
    """``qpos, qvel`` = the plant's, with the measured ``(2, 3)`` ``q, qd`` at the actuated
    joints (a controller's model at the state its controller sees)."""
    qpos[:] = plant_qpos
    qvel[:] = plant_qvel
    for side in range(2):
        for joint in range(3):
            qpos[qpos_index[side, joint]] = q[side, joint]
            qvel[dof_index[side, joint]] = qd[side, joint]


class SitToStandPhysics(dm_mujoco.Physics):
    """Physics of the human-exoskeleton plant with accessors named after what they hold.

    All per-joint accessors return ``(2, 3)`` arrays: sides (right, left) x joints
    (hip, knee, ankle), in OpenSim's sign convention. The human's joints (lumbar
    flexion, both shoulders and elbows, :data:`~sts_repro.model.builder.HUMAN_HINGES`)
    have their own: ``human_qpos_index``, ``human_dof_index``, ``human_actuator_index``
    ``(k,)``, ``human_columns`` (each one's column in a reference's human joints,
    :data:`~sts_repro.model.builder.HUMAN_JOINTS`), the lumbar's first and also as
    ``trunk_*``.

    The plant carries its uncertainty models (:mod:`sts_repro.task`): :attr:`sensing`,
    :attr:`actuation`, :attr:`human`, which the closed loop runs, and
    :attr:`controller_model`, the model a model-based controller is given (``None``: the
    plant itself). A controller's model is a ``SitToStandPhysics`` of its own whose
    :attr:`measured_plant` is the plant it follows.
    """

    closed_loop: ClosedLoop | None = None
    controller_model: SitToStandPhysics | None = None
    measured_plant: SitToStandPhysics | None = None
    sensing: Sensing = Sensing()
    actuation: Actuation = Actuation()
    human: HumanAssist = HumanAssist()

    @classmethod
    def from_config(
        cls, plant_cfg: Mapping, seated_deg: Mapping, uncertainty: Mapping | None = None
    ) -> SitToStandPhysics:
        """Build the MJCF model from the ``plant`` config node and compile it.

        Parameters
        ----------
        plant_cfg : the ``plant`` config node.
        seated_deg : ``{hip, knee, ankle, trunk[, shoulder, elbow]}`` in degrees, the
            seated keyframe (and
            the seat under it): the first sample of the reference the plant will track,
            :meth:`~sts_repro.reference.trajectory.Reference.seated_posture_deg`.
        uncertainty : a mapping with the uncertainty groups ``controller_model``,
            ``friction``, ``sensing``, ``actuation``, ``human`` (a stage's whole config
            will do); a group it lacks, or ``None``, is the neutral level (the plant its
            own controllers' model, no friction, ideal sensing and actuation, a passive
            human).

        Raises
        ------
        PlantConfigError
            One line naming the key of a bad level.
        """
        groups = {} if uncertainty is None else uncertainty
        xml = model_xml(plant_cfg, seated_deg, groups.get("friction"))
        physics = cls._compile(xml, plant_cfg)
        physics.sensing = Sensing.from_config(groups.get("sensing"))
        physics.actuation = Actuation.from_config(groups.get("actuation"))
        physics.human = HumanAssist.from_config(groups.get("human"))
        model_cfg = groups.get("controller_model")
        source = "plant" if model_cfg is None else model_cfg["source"]
        if source == "nominal":
            person = model_cfg["plant"]
            # The nominal person in the plant's exoskeleton (conf/controller_model/nominal.yaml).
            model_plant_cfg = {
                **{key: plant_cfg[key] for key in plant_cfg},
                "subject": person["subject"],
                "segments": person["segments"],
            }
            model = model_xml(model_plant_cfg, seated_deg)
            if not (model == xml and physics.sensing.ideal):
                physics.controller_model = cls.nominal_model(model, model_plant_cfg, physics)
            # Else the nominal model compiles to the plant's own MJCF and is read at the
            # true state: its M, bias and passive forces there are the plant's, which the
            # tick's mj_step1 has computed, so the plant stands in for it at no cost.
        elif source != "plant":
            raise PlantConfigError(
                f"controller_model.source={source!r}: expected one of {', '.join(MODEL_SOURCES)}"
            )
        return physics

    @classmethod
    def _compile(cls, xml: str, plant_cfg: Mapping) -> SitToStandPhysics:
        """The physics of the MJCF text ``xml`` (with the human's servos of ``plant_cfg``;
        the model has no asset files)."""
        physics = cls.from_xml_string(xml)
        physics.human_servo_gains = _human_servo_gains(plant_cfg)
        physics._index()
        return physics

    @classmethod
    def nominal_model(
        cls, xml: str, model_plant_cfg: Mapping, plant: SitToStandPhysics
    ) -> SitToStandPhysics:
        """A controller's model: ``xml``, the MJCF text that ``model_plant_cfg`` describes (the
        nominal subject in the plant's exoskeleton, built by the same builder with no
        friction), compiled to its own MuJoCo model and data, following ``plant``
        (:meth:`model_dynamics`).

        Its constraints and contacts are switched off: the model reads ``M(q)``, the bias
        and the passive forces only (:meth:`closed_loop_dynamics`), none of which they
        change.
        """
        model = cls._compile(xml, model_plant_cfg)
        if (model.model.nq, model.model.nv) != (plant.model.nq, plant.model.nv):
            raise PlantConfigError("controller_model.plant: not the plant's joints")
        model.model.ptr.opt.disableflags |= _NO_CONSTRAINTS
        model.measured_plant = plant
        raw, plant_raw = model.data.ptr, plant.data.ptr
        model._follow = (model.model.ptr, raw, raw.qpos, raw.qvel, plant_raw.qpos, plant_raw.qvel)
        return model

    def _index(self) -> None:
        m = self.model
        jids = [m.name2id(name, "joint") for name in ACTUATED_JOINTS]
        self.qpos_index = np.array([m.jnt_qposadr[j] for j in jids]).reshape(2, 3)
        self.dof_index = np.array([m.jnt_dofadr[j] for j in jids]).reshape(2, 3)
        self.actuator_index = np.array(
            [m.name2id(name, "actuator") for name in ACTUATED_JOINTS]
        ).reshape(2, 3)
        self._limits = m.actuator_ctrlrange[self.actuator_index[0], 1].copy()
        human = [m.name2id(joint, "joint") for joint, _ in HUMAN_HINGES]
        self.human_qpos_index = np.array([m.jnt_qposadr[j] for j in human])
        self.human_dof_index = np.array([m.jnt_dofadr[j] for j in human])
        self.human_actuator_index = np.array(
            [m.name2id(servo_name(joint), "actuator") for joint, _ in HUMAN_HINGES]
        )
        self.human_columns = np.array([HUMAN_JOINTS.index(kind) for _, kind in HUMAN_HINGES])
        self.trunk_qpos_index = int(self.human_qpos_index[0])
        self.trunk_dof_index = int(self.human_dof_index[0])
        self.trunk_actuator_index = int(self.human_actuator_index[0])
        self._seat_geom = m.name2id("seat", "geom")
        self._foot_r_body = m.name2id("foot_r", "body")
        self._foot_r_site = self._standing_foot_position()
        self._mass_matrix = np.zeros((m.nv, m.nv))
        self._views_of = None
        self._contact_force = np.zeros(6)
        foot_geom = m.name2id("foot_l_geom", "geom")
        half_length = m.geom_size[foot_geom, 0]
        centre = m.geom_pos[foot_geom, 0] + m.body_pos[m.name2id("foot_l", "body"), 0]
        self._support_x = (float(centre - half_length), float(centre + half_length))

    def _standing_foot_position(self) -> np.ndarray:
        data = mujoco.MjData(self.model.ptr)
        mujoco.mj_kinematics(self.model.ptr, data)
        return data.xpos[self._foot_r_body].copy()

    # -- state ------------------------------------------------------------------------
    def joint_angles(self) -> np.ndarray:
        """Hip flexion, knee flexion, ankle dorsiflexion per side, rad, ``(2, 3)``."""
        return self.data.qpos[self.qpos_index]

    def joint_velocities(self) -> np.ndarray:
        """Joint angular velocities, rad/s, ``(2, 3)``."""
        return self.data.qvel[self.dof_index]

    def trunk_angle(self) -> float:
        """Lumbar flexion (the trunk on the pelvis), rad."""
        return float(self.data.qpos[self.trunk_qpos_index])

    def seated_posture(self) -> tuple[np.ndarray, float]:
        """The ``seated`` keyframe: ``(hip, knee, ankle)`` of the right leg and the trunk, rad."""
        qpos = self.model.key_qpos[self.model.name2id("seated", "key")]
        return qpos[self.qpos_index[0]].copy(), float(qpos[self.trunk_qpos_index])

    def seated_human_posture(self) -> np.ndarray:
        """The ``seated`` keyframe's human joints, rad, ``(k,)`` in the order of
        ``human_qpos_index`` (lumbar, shoulders, elbows)."""
        qpos = self.model.key_qpos[self.model.name2id("seated", "key")]
        return qpos[self.human_qpos_index].copy()

    def torque_limits_nm(self) -> np.ndarray:
        """Symmetric actuator limits ``tau_max`` per joint type (``tau_min = -tau_max``)."""
        return self._limits.copy()

    def center_of_mass(self) -> np.ndarray:
        """Whole-body centre of mass in the world frame, m."""
        return self.data.subtree_com[0].copy()

    def support_x_range(self) -> tuple[float, float]:
        """World x of the heel and toe of the feet (the base of support), m."""
        return self._support_x

    def seat_force_n(self) -> float:
        """Normal force the seat carries, N (0 after seat-off)."""
        total = 0.0
        d = self.data
        for i in range(d.ncon):
            contact = d.contact[i]
            if self._seat_geom in (contact.geom1, contact.geom2):
                mujoco.mj_contactForce(self.model.ptr, d.ptr, i, self._contact_force)
                total += self._contact_force[0]
        return float(total)

    def weld_slip_m(self) -> float:
        """Distance of the welded right foot from where it stands in ``qpos0``, m."""
        return float(np.linalg.norm(self.data.xpos[self._foot_r_body] - self._foot_r_site))

    def set_posture(
        self, q3: np.ndarray, trunk_rad: float, arms_rad: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        """Put both legs at the symmetric posture ``q3`` = (hip, knee, ankle) rad, the
        lumbar joint at ``trunk_rad`` and both arms at ``arms_rad`` = (shoulder, elbow)
        flexion rad (default: hanging along the torso), at rest."""
        q3 = np.asarray(q3, dtype=float)
        self.data.qpos[:] = 0.0
        self.data.qvel[:] = 0.0
        self.data.qpos[self.qpos_index] = q3[None, :]
        self.data.qpos[self.human_qpos_index] = np.array([trunk_rad, *arms_rad])[self.human_columns]
        mujoco.mj_forward(self.model.ptr, self.data.ptr)

    def reference_states(self, reference: Reference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(qpos, qvel, qacc)``, ``(N, nq)`` and twice ``(N, nv)``, of the plant following
        ``reference`` exactly: both legs at its angles, the human's joints (lumbar, both
        arms) at its human columns, hip rotation 0."""
        n = len(reference)
        qpos = np.zeros((n, self.model.nq))
        qpos[:, self.qpos_index] = reference.q[:, None, :]
        qpos[:, self.human_qpos_index] = reference.human_q[:, self.human_columns]
        rates = []
        for legs, human in (
            (reference.qd, reference.human_qd),
            (reference.qdd, reference.human_qdd),
        ):
            rate = np.zeros((n, self.model.nv))
            rate[:, self.dof_index] = legs[:, None, :]
            rate[:, self.human_dof_index] = human[:, self.human_columns]
            rates.append(rate)
        return qpos, rates[0], rates[1]

    def reset_to_keyframe(self, name: str) -> None:
        """Reset time, state and solver warm-start to a keyframe (``seated``, ``standing``)."""
        key = self.model.name2id(name, "key")
        mujoco.mj_resetDataKeyframe(self.model.ptr, self.data.ptr, key)
        self.data.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(self.model.ptr, self.data.ptr)

    # -- model terms for the model-based controllers -----------------------------------
    def closed_loop_dynamics(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-side model of the symmetric closed loop at the current state.

        With ``P`` the ``(nv, 3)`` map from a symmetric joint motion to all dofs (both
        legs' hinges of a type together, hip rotation still), the tree's ``M(q)`` and
        bias forces ``c(q, qd) = C qd + G`` (less the passive joint forces) reduce to
        ``M_s = P^T M P`` and ``b_s = P^T c``. The weld does no work along symmetric
        motion, so the two legs together need ``M_s a + b_s``; each leg supplies half:

        .. math:: \\tau = \\tfrac{1}{2} (M_s a + b_s)

        The human's joints (the trunk and both arms) are in it as the rigid-body model a
        controller designer knows: parts of the pelvis at their measured angles and
        velocities, whose accelerations are not known and taken as zero; the human's
        servos are not in it (to the exoskeleton they are unmodelled interaction). Seat
        contact forces are not part of the model either. Uses ``qM``, ``qfrc_bias`` and
        ``qfrc_passive`` as last computed (``mj_step1`` or ``mj_forward``).

        Returns
        -------
        M : (3, 3) ``M_s / 2``, kg m^2, and b : (3,) ``b_s / 2``, Nm: one leg's share, so
            that ``tau = M a + b``. New arrays on every call.
        """
        data = self.data
        if data is not self._views_of:
            # Raw MuJoCo handles and array views (each MjData attribute access builds a new
            # view), refreshed if the physics swaps its data.
            raw = data.ptr
            self._views_of = data
            self._raw = (self.model.ptr, raw, raw.qfrc_bias, raw.qfrc_passive)
        m, d, qfrc_bias, qfrc_passive = self._raw
        mujoco.mj_fullM(m, d, self._mass_matrix)
        inertia, bias = np.empty((3, 3)), np.empty(3)
        _symmetric_dynamics(
            self._mass_matrix, qfrc_bias, qfrc_passive, self.dof_index, inertia, bias
        )
        return inertia, bias

    def model_dynamics(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`closed_loop_dynamics` of this physics as a controller's model, at the
        measured joint state ``q, qd`` (``(2, 3)``, rad and rad/s).

        A model that follows a plant (:meth:`nominal_model`) takes the plant's state with
        ``q, qd`` at the actuated joints (the human's joints and the hip rotations the
        plant's)
        and evaluates ``M(q)``, the bias and the passive forces there
        (``mj_fwdPosition``, ``mj_fwdVelocity``). The plant as its own model (an
        oracle's) is exact in its state too: it returns what the tick's ``mj_step1``
        computed at the true state, and ``q, qd`` are not read.
        """
        if self.measured_plant is not None:
            m, d, qpos, qvel, plant_qpos, plant_qvel = self._follow
            _set_measured_state(
                plant_qpos, plant_qvel, q, qd, self.qpos_index, self.dof_index, qpos, qvel
            )
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fwdVelocity(m, d)
        return self.closed_loop_dynamics()

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics ticks, through the closed loop when one is attached."""
        if self.closed_loop is None:
            super().step(nstep)
        else:
            self.closed_loop.run(nstep)
