"""The plant's bodies, one builder each: a leg (hip yoke, thigh, shank, foot and the seat
contact), the pelvis, the upper body with the head and the arms, and the exoskeleton's
links. :func:`sts_repro.model.builder.build_model` calls them in the kinematic tree's
order (see its module docstring for the frames and sign conventions).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from dm_control import mjcf

from sts_repro.joints import SIDE_SUFFIX, SIDES
from sts_repro.model.anthropometry import Segment

_LATERAL = {"right": -1.0, "left": 1.0}
SEAT_GROUP = 2  # contype/conaffinity bit shared only by the seat and the thigh contacts
_SKIN = [0.86, 0.68, 0.56, 1]
# A leg from the hip down, each body with the joint at its proximal end.
_LEG = (("hip_yoke", "hip_rotation"), ("thigh", "hip"), ("shank", "knee"), ("foot", "ankle"))
TRUNK_JOINT = "lumbar"
_TRUNK_FLEXION_AXIS = (0, 1, 0)  # +y: the trunk's top tips forward (+x)
_ARM_FLEXION_AXIS = (0, -1, 0)  # -y: a hanging segment's end swings forward (+x)


def _segment_inertial(body, segment: Segment, com_pos, long_axis: int, radius_m: float) -> None:
    diag = [segment.transverse_inertia_kgm2] * 3
    # Longitudinal moment of a solid cylinder of the segment's radius, at most the sum of
    # the two transverse ones (a rigid body's triangle inequality; equality is a thin
    # disc): the radii are fixed, the transverse moments scale with stature, and a short
    # subject's pelvis (under 1.52 m) would otherwise have an impossible inertia.
    diag[long_axis] = min(0.5 * segment.mass_kg * radius_m**2, 2 * diag[0 if long_axis else 1])
    body.add("inertial", pos=com_pos, mass=segment.mass_kg, diaginertia=diag)


def _add_exo_link(parent, name: str, link_cfg: Mapping, origin, along, lateral_sign: float):
    """A jointless body carrying one Table 1 link.

    CAD axes are mapped as: x forward, y along the segment (``along``, a unit vector in
    the parent frame), z outward (lateral); the principal moments follow the same map.
    """
    com_cad = np.asarray(link_cfg["com_m"], dtype=float)
    inertia = np.asarray(link_cfg["inertia_gm2"], dtype=float) * 1e-3
    along = np.asarray(along, dtype=float)
    outward = np.array([0.0, lateral_sign, 0.0])
    com = com_cad[0] * np.array([1.0, 0.0, 0.0]) + com_cad[1] * along + com_cad[2] * outward
    # Principal moments about body x, y, z: CAD x -> x, CAD z -> y (lateral), CAD y -> the
    # segment axis, which is vertical (z) or, for the backboard/brackets, lateral (y).
    if abs(along[2]) > 0.5:
        diag = [inertia[0], inertia[2], inertia[1]]
    else:
        diag = [inertia[0], inertia[1], inertia[2]]
    body = parent.add("body", name=f"exo_{name}", pos=origin)
    body.add("inertial", pos=com, mass=float(link_cfg["mass_kg"]), diaginertia=diag)
    body.add(
        "geom",
        name=f"exo_{name}_geom",
        type="box",
        size=[0.012, 0.012, 0.012],
        pos=com,
        rgba=[0.75, 0.75, 0.8, 1],
        contype=0,
        conaffinity=0,
        mass=0,
    )
    return body


def _limb_segment(body, geom_name: str, segment: Segment, com_pos, end, radius: float, rgba):
    """A thigh or shank: its inertial along the body's z axis and a capsule from the joint."""
    _segment_inertial(body, segment, com_pos, 2, radius)
    _capsule(body, geom_name, [0, 0, 0], end, radius, rgba)


def _foot(body, side: str, foot: Segment, length_m: float, heel_m: float, height_m: float, rgba):
    """A foot from heel to toe, ``height_m`` above its ankle frame (negative: below)."""
    centre = [length_m / 2 - heel_m, 0, height_m / 2]
    body.add(
        "inertial", pos=centre, mass=foot.mass_kg, diaginertia=[foot.transverse_inertia_kgm2] * 3
    )
    body.add(
        "geom",
        name=f"foot_{side}_geom",
        type="box",
        size=[length_m / 2, 0.045, abs(height_m) / 2],
        pos=centre,
        rgba=rgba,
        contype=0,
        conaffinity=0,
        mass=0,
    )


def _capsule(body, name: str, start, end, radius: float, rgba) -> None:
    body.add(
        "geom",
        name=name,
        type="capsule",
        fromto=list(start) + list(end),
        size=[radius],
        rgba=rgba,
        contype=0,
        conaffinity=0,
        mass=0,
    )


def add_leg(
    parent: mjcf.Element,
    side: str,
    origin: list[float],
    segments: Mapping[str, Segment],
    geometry: Mapping,
    height_m: float,
    add_hinge: Callable[[mjcf.Element, str, str], None],
) -> dict[str, mjcf.Element]:
    """Add one leg's hip yoke, thigh, shank, foot and seat contact, starting at ``origin``.

    The right leg descends from ``parent`` (the HAT): each body's frame sits at its
    proximal joint and its segment runs down the frame's -z axis. The left leg climbs
    from its foot, fixed to ``parent`` (the world): each body's frame sits at its distal
    joint (the foot's on the ground), its segment runs up +z, and the hip rotation hinge
    above the yoke belongs to the HAT, which the caller adds.

    Parameters
    ----------
    add_hinge : ``add_hinge(body, joint, side)`` adds the hinge ``joint`` at ``body``'s frame.

    Returns
    -------
    The leg's bodies by segment name: ``hip_yoke``, ``thigh``, ``shank``, ``foot``.
    """
    climbing = side == "left"
    # +z runs up the leg or down it; an int, since -1.0 * 0 would write -0 into the MJCF.
    up = 1 if climbing else -1
    chain = _leg_chain(climbing)

    def along(length_m: float, from_proximal_m: float) -> float:
        """Frame z of the point ``from_proximal_m`` along a segment from its proximal joint."""
        return length_m - from_proximal_m if climbing else -from_proximal_m

    suffix = SIDE_SUFFIX[side]
    foot = segments["foot"]
    ankle_h = float(geometry["ankle_height_fraction"]) * height_m
    heel = float(geometry["heel_fraction"]) * foot.length_m
    # Each body's extent along the leg: where the next body's frame sits.
    span = {
        "hip_yoke": 0,
        "thigh": segments["thigh"].length_m,
        "shank": segments["shank"].length_m,
        "foot": ankle_h,
    }
    bodies = {}
    body, pos = parent, origin
    for name, joint in chain:
        body = body.add("body", name=f"{name}_{suffix}", pos=pos)
        if joint is not None:
            add_hinge(body, joint, side)
        if name in ("thigh", "shank"):
            segment = segments[name]
            _limb_segment(
                body,
                f"{name}_{suffix}_geom",
                segment,
                [0, 0, along(segment.length_m, segment.com_from_proximal_m)],
                [0, 0, up * segment.length_m],
                float(geometry[f"{name}_radius_m"]),
                _SKIN,
            )
        elif name == "foot":
            _foot(body, suffix, foot, foot.length_m, heel, up * ankle_h, _SKIN)
        bodies[name] = body
        pos = [0, 0, up * span[name]]

    # Seat contact: one sphere under the hip, on the thigh. Only the two of them touch the seat.
    contact_off = float(geometry["seat_contact_offset_m"])
    _add_seat_contact(
        bodies["thigh"],
        suffix,
        float(geometry["seat_contact_radius_m"]),
        along(segments["thigh"].length_m, contact_off),
    )
    return bodies


def _leg_chain(climbing: bool) -> list[tuple[str, str | None]]:
    """``(body, hinge at its frame)`` of a leg in tree order: hip yoke to foot descending,
    foot to hip yoke climbing (each body's hinge then the one at its distal end)."""
    if not climbing:
        return list(_LEG)
    bodies_down = [body for body, _ in _LEG]
    joints_down = [joint for _, joint in _LEG]
    return list(zip(bodies_down[::-1], [None, *joints_down[:0:-1]], strict=True))


def _add_seat_contact(thigh_body, suffix: str, radius_m: float, z_m: float) -> None:
    """The thigh's seat contact sphere, frame z ``z_m``: the only geom the seat touches."""
    thigh_body.add(
        "geom",
        name=f"seat_contact_{suffix}",
        type="sphere",
        size=[radius_m],
        pos=[0, 0, z_m],
        rgba=[0.5, 0.3, 0.3, 0.3],
        contype=SEAT_GROUP,
        conaffinity=0,
        condim=3,
        mass=0,
    )


def _exo_links_on(plant_cfg: Mapping, segment: str, side: str | None) -> list[tuple[str, Mapping]]:
    links = []
    for name, link in plant_cfg["exoskeleton"].items():
        if link["segment"] != segment:
            continue
        if side is not None and not link["bilateral"]:
            continue
        if side is None and link["bilateral"]:
            continue
        links.append((name if side is None else f"{name}_{side[0]}", link))
    return links


def add_pelvis(
    left_yoke: mjcf.Element,
    pelvis: Segment,
    geometry: Mapping,
    hip_half_m: float,
    hinge: Callable[[mjcf.Element, str, str], None],
) -> mjcf.Element:
    """The pelvis on the left hip yoke's rotation hinge, spanning both hips."""
    pelvis_body = left_yoke.add("body", name="pelvis", pos=[0, 0, 0])
    hinge(pelvis_body, "hip_rotation", "left")
    trunk_r = float(geometry["trunk_radius_m"])
    _segment_inertial(pelvis_body, pelvis, [0, -hip_half_m, pelvis.com_from_proximal_m], 2, trunk_r)
    _capsule(pelvis_body, "pelvis_geom", [0, 0, 0], [0, -2 * hip_half_m, 0], 0.06, _SKIN)
    return pelvis_body


def add_upper_body(
    pelvis_body: mjcf.Element,
    segments: Mapping[str, Segment],
    geometry: Mapping,
    height_m: float,
    hip_half_m: float,
    ranges: Mapping,
    damping: float,
) -> None:
    """The upper body (HAT less the pelvis) on the lumbar hinge, midway between the hips,
    ``pelvis.length_m`` up, with the head and both arms."""
    pelvis, upper = segments["pelvis"], segments["upper_body"]
    trunk_r = float(geometry["trunk_radius_m"])
    trunk_body = pelvis_body.add("body", name="trunk", pos=[0, -hip_half_m, pelvis.length_m])
    trunk_body.add(
        "joint",
        name=TRUNK_JOINT,
        type="hinge",
        axis=_TRUNK_FLEXION_AXIS,
        range=ranges["trunk"],
        damping=damping,
    )
    _segment_inertial(trunk_body, upper, [0, 0, upper.com_from_proximal_m], 2, trunk_r)
    _capsule(
        trunk_body,
        "trunk_geom",
        [0, 0, 0],
        [0, 0, upper.length_m - 0.05],
        trunk_r,
        _SKIN,
    )
    trunk_body.add(
        "geom",
        name="head_geom",
        type="sphere",
        size=[0.1],
        pos=[0, 0, upper.length_m + 0.12],
        rgba=_SKIN,
        contype=0,
        conaffinity=0,
        mass=0,
    )
    _add_arms(trunk_body, segments, geometry, height_m, upper.length_m, ranges, damping)


def add_exoskeleton_links(
    plant_cfg: Mapping,
    pelvis_body: mjcf.Element,
    legs: Mapping[str, Mapping[str, mjcf.Element]],
    segments: Mapping[str, Segment],
    geometry: Mapping,
    hip_half_m: float,
) -> None:
    """The exoskeleton's links (Table 1), each a jointless body on the segment it rides:
    the backboard on the pelvis, then each side's links."""
    trunk_r = float(geometry["trunk_radius_m"])
    for name, link in _exo_links_on(plant_cfg, "pelvis", None):
        _add_backboard(pelvis_body, name, link, hip_half_m, trunk_r)
    lat_exo = float(geometry["exo_lateral_offset_m"])
    for side in ("left", "right"):
        _add_side_exo_links(plant_cfg, pelvis_body, legs[side], side, segments, hip_half_m, lat_exo)


def _add_backboard(
    pelvis_body: mjcf.Element, name: str, link: Mapping, hip_half_m: float, trunk_r: float
) -> None:
    """The backboard link behind the pelvis: CAD y up the back, CAD z behind it."""
    body = pelvis_body.add("body", name=f"exo_{name}", pos=[0, -hip_half_m, 0])
    com = np.asarray(link["com_m"], dtype=float)
    inertia = np.asarray(link["inertia_gm2"], dtype=float) * 1e-3
    body.add(
        "inertial",
        pos=[-com[2] - trunk_r, com[0], com[1] + 0.1],
        mass=float(link["mass_kg"]),
        diaginertia=[inertia[2], inertia[0], inertia[1]],
    )
    body.add(
        "geom",
        name=f"exo_{name}_geom",
        type="box",
        size=[0.01, 0.12, 0.19],
        pos=[-trunk_r - 0.02, 0, 0.25],
        rgba=[0.75, 0.75, 0.8, 1],
        contype=0,
        conaffinity=0,
        mass=0,
    )


def _add_side_exo_links(
    plant_cfg: Mapping,
    pelvis_body: mjcf.Element,
    leg: Mapping[str, mjcf.Element],
    side: str,
    segments: Mapping[str, Segment],
    hip_half_m: float,
    lat_exo_m: float,
) -> None:
    """One side's bilateral links, ``lat_exo_m`` outside its segments: on the pelvis, the
    hip yoke, the thigh, the shank (from the knee or the ankle) and the foot."""
    thigh, shank = segments["thigh"], segments["shank"]
    up, down = (0, 0, 1), (0, 0, -1)
    sign = _LATERAL[side]
    out = [0, sign * lat_exo_m, 0]
    hip_on_hat = [0, 0 if side == "left" else -2 * hip_half_m, 0]
    climbing = side == "left"  # left frames sit at the distal joint, right at the proximal
    hip_on_thigh = [0, out[1], thigh.length_m if climbing else 0]
    knee_on_shank = [0, out[1], shank.length_m if climbing else 0]
    ankle_on_shank = [0, out[1], 0 if climbing else -shank.length_m]
    thigh_down = down
    for name, link in _exo_links_on(plant_cfg, "pelvis", side):
        _add_exo_link(
            pelvis_body, name, link, [0, hip_on_hat[1] + sign * lat_exo_m, 0], (0, sign, 0), sign
        )
    for name, link in _exo_links_on(plant_cfg, "hip_yoke", side):
        _add_exo_link(leg["hip_yoke"], name, link, out, thigh_down, sign)
    for name, link in _exo_links_on(plant_cfg, "thigh", side):
        _add_exo_link(leg["thigh"], name, link, hip_on_thigh, thigh_down, sign)
    for name, link in _exo_links_on(plant_cfg, "shank", side):
        if link["origin"] == "ankle":
            _add_exo_link(leg["shank"], name, link, ankle_on_shank, up, sign)
        else:
            _add_exo_link(leg["shank"], name, link, knee_on_shank, down, sign)
    for name, link in _exo_links_on(plant_cfg, "foot", side):
        foot_origin = [0, out[1], 0]
        _add_exo_link(leg["foot"], name, link, foot_origin, (0, 0, -1), sign)


def _add_arms(
    trunk_body: mjcf.Element,
    segments: Mapping[str, Segment],
    geometry: Mapping,
    height_m: float,
    shoulder_z_m: float,
    ranges: Mapping,
    damping: float,
) -> None:
    """Hang an arm on each side of the upper body: the upper arm on a shoulder flexion
    hinge at the glenohumeral joint (``shoulder_z_m`` up the upper body, the HAT's top,
    half the shoulder width out), the forearm with the hand on an elbow flexion hinge;
    each segment's frame at its proximal joint, the segment down its -z axis."""
    half_width = 0.5 * float(geometry["shoulder_separation_fraction"]) * height_m
    radius = float(geometry["arm_radius_m"])
    upper_arm, forearm = segments["upper_arm"], segments["forearm_hand"]
    for side in SIDES:
        suffix = SIDE_SUFFIX[side]
        arm = trunk_body.add(
            "body", name=f"upper_arm_{suffix}", pos=[0, _LATERAL[side] * half_width, shoulder_z_m]
        )
        lower = arm.add("body", name=f"forearm_{suffix}", pos=[0, 0, -upper_arm.length_m])
        for body, joint, segment in ((arm, "shoulder", upper_arm), (lower, "elbow", forearm)):
            body.add(
                "joint",
                name=f"{joint}_{suffix}",
                type="hinge",
                axis=_ARM_FLEXION_AXIS,
                range=ranges[joint],
                damping=damping,
            )
            _limb_segment(
                body,
                f"{body.name}_geom",
                segment,
                [0, 0, -segment.com_from_proximal_m],
                [0, 0, -segment.length_m],
                radius,
                _SKIN,
            )
