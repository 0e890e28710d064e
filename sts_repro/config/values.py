"""Values that several groups share: one number per joint type, a posture in deg.

Not a ``conf/`` group of their own: ``plant``, ``controller``, ``reference`` and
``friction`` nodes hold them (``kp: {hip, knee, ankle}``, ``seated_deg: {...}``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class JointValues:
    """One value per joint type (a gain, a torque limit, an angle in deg, a sign)."""

    hip: float
    knee: float
    ankle: float


@dataclass
class PostureValues:
    """A symmetric posture, deg: the three joint types, the trunk (lumbar flexion) and the
    arms (shoulder and elbow flexion, both sides; 0: hanging straight along the torso)."""

    hip: float
    knee: float
    ankle: float
    trunk: float
    shoulder: float = 0.0
    elbow: float = 0.0
