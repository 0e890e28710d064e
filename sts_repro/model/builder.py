"""The MJCF model of the human wearing the bilateral exoskeleton, built with dm_control.mjcf.

Frames: x forward, y to the subject's left, z up. The kinematic tree starts at the left
foot, fixed to the world, and climbs the left leg to the pelvis, then descends the right
leg to the right foot, which a weld equality holds to the ground. The two legs and the
pelvis therefore form the closed kinematic loop of the paper. Above the pelvis, the
lumbar hinge carries the upper body (thorax, abdomen, head: Winter's HAT less the pelvis
and the arms), and the upper body carries the two arms on a shoulder and an elbow
flexion hinge each. These five are the human's joints (:data:`HUMAN_HINGES`): the
human's own servos drive them through the actuators ``<joint>_servo`` (``lumbar_servo``
first), which are not among the exoskeleton's six.

Every hinge reads in OpenSim's sign convention on both legs (hip flexion, knee flexion,
ankle dorsiflexion positive): on the left leg the tree runs distal-to-proximal, so its
hinge axes are the right leg's, negated. The lumbar hinge reads flexion positive (the
trunk tipping forward on the pelvis), the shoulder and elbow hinges flexion positive (the
arm forward of the torso, the forearm forward of the upper arm); 0 is the arm hanging
straight along the torso. ``qpos0`` is the upright standing posture, arms hanging.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Mapping
from typing import Any

import mujoco
import numpy as np
from dm_control import mjcf
from omegaconf import OmegaConf

from sts_repro.joints import JOINTS, SIDE_SUFFIX, SIDES, joint_name
from sts_repro.model.anthropometry import PlantConfigError, human_segments
from sts_repro.model.bodies import (
    SEAT_GROUP,
    TRUNK_JOINT,
    add_exoskeleton_links,
    add_leg,
    add_pelvis,
    add_upper_body,
)

# Hinge axes for flexion-positive angles; the left leg's tree is reversed (see module doc).
_FLEXION_AXIS = {
    "right": {"hip": (0, -1, 0), "knee": (0, 1, 0), "ankle": (0, -1, 0)},
    "left": {"hip": (0, 1, 0), "knee": (0, -1, 0), "ankle": (0, 1, 0)},
}
TRUNK_SERVO = "lumbar_servo"  # the human's actuator on the lumbar joint
HUMAN_JOINTS: tuple[str, ...] = ("trunk", "shoulder", "elbow")
"""The human's joint types, as a posture or a reference names them."""
HUMAN_HINGES: tuple[tuple[str, str], ...] = (
    (TRUNK_JOINT, "trunk"),
    ("shoulder_r", "shoulder"),
    ("shoulder_l", "shoulder"),
    ("elbow_r", "elbow"),
    ("elbow_l", "elbow"),
)
"""The human's hinges in the plant, ``(MuJoCo joint, joint type)``, in the order of their
servo actuators (``<joint>_servo``, after the exoskeleton's six)."""


def servo_name(joint: str) -> str:
    """The human's servo actuator on the MuJoCo joint ``joint``."""
    return f"{joint}_servo"


def exoskeleton_mass_kg(plant_cfg: Mapping) -> float:
    """Total exoskeleton mass: bilateral links count twice."""
    return sum(
        float(link["mass_kg"]) * (2 if link["bilateral"] else 1)
        for link in plant_cfg["exoskeleton"].values()
    )


def posture_qpos(model: mujoco.MjModel, posture_deg: Mapping) -> np.ndarray:
    """``qpos`` of ``model`` for a symmetric posture, hip rotation 0.

    Parameters
    ----------
    model : the compiled plant; each hinge's place in ``qpos`` is its ``jnt_qposadr``.
    posture_deg : ``{hip, knee, ankle, trunk[, shoulder, elbow]}`` in degrees, the legs'
        angles applied to both legs, ``trunk`` the lumbar flexion, ``shoulder`` and
        ``elbow`` both arms' (0, hanging along the torso, when absent).

    Returns
    -------
    (nq,) joint angles in rad.
    """
    missing = [j for j in (*JOINTS, "trunk") if j not in posture_deg]
    if missing:
        raise PlantConfigError(f"posture {dict(posture_deg)}: missing {missing[0]!r}")
    qpos = np.zeros(model.nq)
    names = {joint_name(joint, side): joint for side in SIDES for joint in JOINTS}
    names.update(HUMAN_HINGES)
    for name, joint in names.items():
        joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        qpos[model.jnt_qposadr[joint_id]] = np.deg2rad(float(posture_deg.get(joint, 0.0)))
    return qpos


def joint_friction(friction_cfg: Mapping | None) -> dict[str, tuple[float, float]]:
    """``{joint: (coulomb Nm, viscous Nm s/rad)}`` of the actuated joints from a
    ``friction`` node (``coulomb_nm`` and ``viscous_nms_per_rad``, one value per joint
    type); ``None``: no friction.

    Raises
    ------
    PlantConfigError
        ``friction.<key>.<joint>`` when a value is negative or not finite.
    """
    out = {joint: (0.0, 0.0) for joint in JOINTS}
    if friction_cfg is None:
        return out
    values = {}
    for key in ("coulomb_nm", "viscous_nms_per_rad"):
        for joint in JOINTS:
            value = float(friction_cfg[key][joint])
            if not (np.isfinite(value) and value >= 0):
                raise PlantConfigError(f"friction.{key}.{joint}={value:g} must be >= 0")
            values[key, joint] = value
    return {j: (values["coulomb_nm", j], values["viscous_nms_per_rad", j]) for j in JOINTS}


def build_model(
    plant_cfg: Mapping, seated_deg: Mapping, friction_cfg: Mapping | None = None
) -> mjcf.RootElement:
    """Build the MJCF model of the plant.

    Parameters
    ----------
    plant_cfg : the ``plant`` config node (``conf/plant/default.yaml``, typed by
        :class:`sts_repro.config.PlantConfig`).
    seated_deg : ``{hip, knee, ankle, trunk[, shoulder, elbow]}`` in degrees, where the
        plant starts: the first sample of the reference it will track.
    friction_cfg : the ``friction`` node (:func:`joint_friction`), Coulomb and viscous
        friction of the six actuated hinges; ``None``: none.

    Returns
    -------
    The MJCF root, with keyframes ``seated`` (``seated_deg``) and ``standing``
    (``plant.postures_deg.standing``), a seat whose top touches the thigh contact
    spheres in the seated keyframe, and a ``side`` camera.
    """
    exo_mass = exoskeleton_mass_kg(plant_cfg)
    total_mass = float(plant_cfg["subject"]["mass_kg"])
    height = float(plant_cfg["subject"]["height_m"])
    seg = human_segments(plant_cfg["segments"], total_mass - exo_mass, height)
    geo = plant_cfg["geometry"]
    timestep = float(plant_cfg["physics"]["timestep_s"])
    if not 0 < timestep <= 0.01:
        raise PlantConfigError(f"plant.physics.timestep_s must be in (0, 0.01] s, got {timestep}")
    hip_half = 0.5 * float(geo["hip_separation_fraction"]) * height

    root = _new_root(timestep)
    hinge, ranges, damping = _hinge_builder(plant_cfg["joints"], joint_friction(friction_cfg))
    _add_scenery(root)
    # Left leg, climbing from the fixed foot to the hip; the HAT on its hip yoke; the right
    # leg descending from the HAT to the foot the weld holds.
    left = add_leg(root.worldbody, "left", [0, hip_half, 0], seg, geo, height, hinge)
    pelvis_body = add_pelvis(left["hip_yoke"], seg["pelvis"], geo, hip_half, hinge)
    add_upper_body(pelvis_body, seg, geo, height, hip_half, ranges, damping)
    legs = {
        "left": left,
        "right": add_leg(pelvis_body, "right", [0, -2 * hip_half, 0], seg, geo, height, hinge),
    }
    add_exoskeleton_links(plant_cfg, pelvis_body, legs, seg, geo, hip_half)
    _add_actuators(root, plant_cfg)

    physics = mjcf.Physics.from_mjcf_model(root)
    postures = {"seated": seated_deg, "standing": plant_cfg["postures_deg"]["standing"]}
    _place_seat(root, physics, posture_qpos(physics.model.ptr, postures["seated"]), geo)
    for key, posture in postures.items():
        root.keyframe.add("key", name=key, qpos=posture_qpos(physics.model.ptr, posture))
    return root


MODEL_XML_KEPT = 512
"""Distinct plants whose MJCF text :func:`model_xml` keeps (about 12 kB each): more than
the uncertainty study's population axis builds (a plant, a nominal model and a reference
plant per subject and level), so that its other controllers' jobs in the same launcher
worker find them all."""


def model_xml(plant_cfg: Mapping, seated_deg: Mapping, friction_cfg: Mapping | None = None) -> str:
    """The MJCF text of :func:`build_model`, built once per distinct set of arguments.

    Building the MJCF with dm_control costs about five times compiling its text (60 ms
    against 12 ms): a study's cell needs the plant, its controllers' nominal model and the
    plant its reference is balanced on, and a study's controllers run the same subjects
    (a launcher's worker runs job after job in one process), so the text is kept for the
    last :data:`MODEL_XML_KEPT` distinct plants, keyed by the
    arguments' values in their order (config nodes resolved) and built from those values.
    """
    # Unsorted: the order of the config's entries is the order of the model's bodies.
    key = json.dumps([plant_cfg, seated_deg, friction_cfg], default=_json_value)
    return _model_xml(key)


@functools.lru_cache(maxsize=MODEL_XML_KEPT)
def _model_xml(key: str) -> str:
    plant_cfg, seated_deg, friction_cfg = json.loads(key)
    return build_model(plant_cfg, seated_deg, friction_cfg).to_xml_string()


def _json_value(node: Any) -> Any:
    """What ``json`` writes for a value it has no rule for: a config node's resolved
    containers, a mapping's dict, a numpy scalar's Python number."""
    if OmegaConf.is_config(node):
        return OmegaConf.to_container(node, resolve=True)
    if isinstance(node, Mapping):
        return dict(node)
    if isinstance(node, np.generic):
        return node.item()
    raise TypeError(f"not a plant config value: {type(node).__name__}")


def _new_root(timestep_s: float) -> mjcf.RootElement:
    """An empty model with the plant's compiler, integrator and visual settings."""
    root = mjcf.RootElement(model="sts_exoskeleton")
    root.compiler.angle = "radian"
    root.compiler.autolimits = True
    root.option.timestep = timestep_s
    # Euler integrates joint damping implicitly and supports mj_step1/mj_step2, which the
    # 1 kHz closed loop uses to read M(q) and bias forces at the current state.
    root.option.integrator = "Euler"
    root.visual.headlight.ambient = [0.5, 0.5, 0.5]
    root.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    root.visual.__getattr__("global").offwidth = 1280
    root.visual.__getattr__("global").offheight = 720
    return root


def _hinge_builder(
    jcfg: Mapping, friction: Mapping[str, tuple[float, float]]
) -> tuple[Callable[[mjcf.Element, str, str], None], dict[str, list[float]], float]:
    """``(hinge, ranges_rad, damping_nms_per_rad)`` of the ``plant.joints`` node:
    ``hinge(body, joint, side)`` adds a leg's hinge ``joint`` (with ``friction``, per
    :func:`joint_friction`) at ``body``'s frame.

    Raises
    ------
    PlantConfigError
        For a negative armature or a joint range whose low end is not below its high end.
    """
    damping = float(jcfg["damping_nms_per_rad"])
    armature = float(jcfg["armature_kgm2"])
    actuator_armature = float(jcfg["actuator_armature_kgm2"])
    if actuator_armature < 0 or armature < 0:
        raise PlantConfigError("plant.joints armature values must be >= 0 kg m^2")
    ranges = {k: np.deg2rad(v).tolist() for k, v in jcfg["range_deg"].items()}
    for key in ("hip", "knee", "ankle", "hip_rotation", "trunk", "shoulder", "elbow"):
        lo, hi = ranges[key]
        if not lo < hi:
            raise PlantConfigError(
                f"plant.joints.range_deg.{key} must be [low, high] with low < high"
            )

    def hinge(body, joint: str, side: str) -> None:
        if joint == "hip_rotation":
            # Passive: present in the exoskeleton, not actuated (paper Sec. 2.1).
            axis = [0, 0, 1]
            joint_damping = float(jcfg["hip_rotation_damping_nms_per_rad"])
            extra = {"stiffness": float(jcfg["hip_rotation_stiffness_nm_per_rad"])}
        else:
            # The exoskeleton's joint friction (the friction group): Coulomb as MuJoCo's
            # frictionloss (a dry-friction constraint), viscous on top of the hinge damping.
            coulomb, viscous = friction[joint]
            axis, joint_damping = _FLEXION_AXIS[side][joint], damping + viscous
            extra = {"frictionloss": coulomb} if coulomb > 0 else {}
        body.add(
            "joint",
            name=f"{joint}_{SIDE_SUFFIX[side]}",
            type="hinge",
            axis=axis,
            range=ranges[joint],
            damping=joint_damping,
            # Actuated hinges carry the reflected inertia of the exoskeleton's motor.
            armature=armature if joint == "hip_rotation" else actuator_armature,
            **extra,
        )

    return hinge, ranges, damping


def _add_scenery(root: mjcf.RootElement) -> None:
    """The checkered floor (visual only: the feet are held, not in contact), a light and
    the ``side`` camera."""
    world = root.worldbody
    root.asset.add(
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width=256,
        height=256,
        rgb1=[0.82, 0.84, 0.86],
        rgb2=[0.72, 0.74, 0.76],
    )
    root.asset.add("material", name="grid", texture="grid", texrepeat=[8, 8])
    world.add(
        "geom",
        name="floor",
        type="plane",
        size=[3, 3, 0.1],
        material="grid",
        contype=0,
        conaffinity=0,
    )
    world.add("light", name="key", pos=[0.5, -2.0, 3.0], dir=[-0.2, 0.6, -1.0], diffuse=[0.6] * 3)
    world.add("camera", name="side", pos=[0.1, -3.2, 0.95], xyaxes=[1, 0, 0, 0, 0, 1], fovy=45)


def _add_actuators(root: mjcf.RootElement, plant_cfg: Mapping) -> None:
    """The exoskeleton's motors (named after their joints, symmetric limits), the weld
    that closes the loop, and the human's servos."""
    limits = plant_cfg["torque_limit_nm"]
    for side in SIDES:
        for joint in JOINTS:
            limit = float(limits[joint])
            if not np.isfinite(limit) or limit <= 0:
                raise PlantConfigError(
                    f"plant.torque_limit_nm.{joint} must be positive (tau_min = -tau_max), "
                    f"got {limit}"
                )
            name = joint_name(joint, side)
            root.actuator.add(
                "motor",
                name=name,
                joint=name,
                gear=[1],
                ctrlrange=[-limit, limit],
                ctrllimited=True,
            )

    # The closed loop: the right foot held where it stands in qpos0 (standing).
    root.equality.add(
        "weld",
        name="right_foot_on_ground",
        body1="foot_r",
        solref=list(plant_cfg["physics"]["weld_solref"]),
    )

    # The human's servos: plain motors the closed loop drives (their torque is the
    # plant's, not the exoskeleton's); no limit, the report gives the trunk's peak.
    for joint, _ in HUMAN_HINGES:
        root.actuator.add("motor", name=servo_name(joint), joint=joint, gear=[1])


def _place_seat(
    root: mjcf.RootElement, physics: mjcf.Physics, seated_qpos: np.ndarray, geometry: Mapping
) -> None:
    """Add the seat so that its top touches the thigh contacts at ``seated_qpos``.

    ``physics`` is ``root`` compiled before the seat is added.
    """
    physics.data.qpos[:] = seated_qpos
    mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
    geom_ids = [physics.model.name2id(f"seat_contact_{s}", "geom") for s in ("l", "r")]
    centres = physics.data.geom_xpos[geom_ids]
    radius = float(geometry["seat_contact_radius_m"])
    top_z = float(centres[:, 2].min() - radius)
    hip_x = float(physics.named.data.xpos["hip_yoke_l"][0])
    contact_x = float(centres[:, 0].mean())
    if top_z <= 0.05:
        raise PlantConfigError(
            f"the seated posture (the reference's first sample) puts the seat top at "
            f"{top_z:.3f} m: not a seated posture"
        )
    back, front = hip_x - 0.15, contact_x + 0.15
    root.worldbody.add(
        "geom",
        name="seat",
        type="box",
        size=[(front - back) / 2, 0.25, top_z / 2],
        pos=[(front + back) / 2, 0, top_z / 2],
        rgba=[0.45, 0.33, 0.22, 1],
        contype=0,
        conaffinity=SEAT_GROUP,
        condim=3,
        friction=[1.0, 0.005, 0.0001],
    )
