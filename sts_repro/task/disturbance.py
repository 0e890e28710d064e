"""The disturbance: a constant external joint torque over a time window (the paper's
Sec. 4.4), which the closed loop puts in ``qfrc_applied``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sts_repro.joints import JOINTS, SIDES


@dataclass(frozen=True)
class Disturbance:
    """A constant external joint torque over a time window (the paper's Sec. 4.4).

    Positive ``magnitude_nm`` acts in the joint's positive (flexion / dorsiflexion)
    direction, through ``qfrc_applied``.
    """

    joint: str
    magnitude_nm: float
    start_s: float = 5.0
    duration_s: float = 1.0
    sides: tuple[str, ...] = SIDES

    def __post_init__(self) -> None:
        if self.joint not in JOINTS:
            raise ValueError(
                f"disturbance.joint: unknown joint {self.joint!r}; expected one of "
                f"{', '.join(JOINTS)}"
            )
        for side in self.sides:
            if side not in SIDES:
                raise ValueError(
                    f"disturbance.sides: unknown side {side!r}; expected {', '.join(SIDES)}"
                )
        if not self.start_s >= 0:
            raise ValueError(f"disturbance.start_s={self.start_s} must be >= 0")
        if not self.duration_s > 0:
            raise ValueError(f"disturbance.duration_s={self.duration_s} must be > 0")
        if not np.isfinite(self.magnitude_nm):
            raise ValueError(f"disturbance.magnitude_nm={self.magnitude_nm} must be finite")

    def check_within(self, duration_s: float) -> None:
        """Refuse a window that does not lie inside an episode of ``duration_s``."""
        if self.start_s + self.duration_s > duration_s + 1e-9:
            raise ValueError(
                f"disturbance window [{self.start_s}, {self.start_s + self.duration_s}] s "
                f"(disturbance.start_s + duration_s) lies outside the {duration_s} s episode"
            )
