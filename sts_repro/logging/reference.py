"""A reference in a recording, on ``sim_time``:
``/reference/<joint>/{angle_deg,velocity_deg_s,acceleration_deg_s2}`` for the three joint
types, the trunk and the arms, ``/reference/phase`` and ``/reference/events``."""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

from sts_repro.joints import JOINTS
from sts_repro.logging.scene import SIM_TIME
from sts_repro.logging.series import (
    REFERENCE_RGB,
    log_phase_events,
    log_series,
    require_shape,
    series_color,
)
from sts_repro.logging.video import frame_indices
from sts_repro.reference.trajectory import HUMAN_JOINTS


def log_reference(
    rec: rr.RecordingStream,
    reference: Any,
    *,
    prefix: str = "reference",
    rate_hz: float | None = None,
) -> str:
    """Log a :class:`~sts_repro.reference.trajectory.Reference` on ``sim_time``.

    Angles in deg, velocities in deg/s, accelerations in deg/s^2, per joint type and for
    the human's trunk (lumbar flexion), shoulder and elbow; the phase index and its
    changes as text.
    ``rate_hz`` None logs every sample.
    """
    t = require_shape("t", reference.t, (None,), "reference").astype(float)
    k = t.size
    q = require_shape("q", reference.q, (k, 3), "reference")
    qd = require_shape("qd", reference.qd, (k, 3), "reference")
    qdd = require_shape("qdd", reference.qdd, (k, 3), "reference")
    phase = require_shape("phase", reference.phase, (k,), "reference").astype(int)
    idx = slice(None) if rate_hz is None else frame_indices(t, rate_hz)
    time = rr.TimeColumn(SIM_TIME, duration=t[idx])
    root = f"/{prefix}"
    # The human's joints: the trunk, then the arms' shoulder and elbow.
    human = [
        np.hstack(
            [
                require_shape(
                    f"trunk_{key}", getattr(reference, f"trunk_{key}"), (k,), "reference"
                )[:, None],
                require_shape(f"arm_{key}", getattr(reference, f"arm_{key}"), (k, 2), "reference"),
            ]
        )
        for key in ("q", "qd", "qdd")
    ]
    quantities = (
        ("angle_deg", np.hstack([q, human[0]])),
        ("velocity_deg_s", np.hstack([qd, human[1]])),
        ("acceleration_deg_s2", np.hstack([qdd, human[2]])),
    )
    for j, joint in enumerate((*JOINTS, *HUMAN_JOINTS)):
        for quantity, values in quantities:
            log_series(
                rec,
                f"{root}/{joint}/{quantity}",
                time,
                np.rad2deg(values[idx, j]),
                name=f"{joint} {quantity}",
                color=series_color(j),
            )
    log_series(
        rec, f"{root}/phase", time, phase[idx].astype(float), name="phase", color=REFERENCE_RGB
    )
    log_phase_events(rec, f"{root}/events", t, phase)
