"""Joint and side naming shared by the model, the controllers and the reports.

Arrays that hold one value per actuated joint are shaped ``(2, 3)``: rows are the
sides in :data:`SIDES` order (right, left), columns the joint types in :data:`JOINTS`
order (hip, knee, ankle). Reference trajectories hold one column per joint type and
are applied to both sides (the paper's symmetric sit-to-stand).

Sign conventions follow OpenSim's: hip flexion, knee flexion and ankle dorsiflexion
are positive. Angles are radians inside the library; ``_deg`` names mark degrees.
"""

JOINTS: tuple[str, str, str] = ("hip", "knee", "ankle")
SIDES: tuple[str, str] = ("right", "left")
SIDE_SUFFIX: dict[str, str] = {"right": "r", "left": "l"}


def joint_name(joint: str, side: str) -> str:
    """MuJoCo name of an actuated joint (and of its actuator), e.g. ``knee_r``."""
    if joint not in JOINTS:
        raise ValueError(f"unknown joint {joint!r}; expected one of {', '.join(JOINTS)}")
    if side not in SIDES:
        raise ValueError(f"unknown side {side!r}; expected one of {', '.join(SIDES)}")
    return f"{joint}_{SIDE_SUFFIX[side]}"


ACTUATED_JOINTS: tuple[str, ...] = tuple(joint_name(j, s) for s in SIDES for j in JOINTS)
