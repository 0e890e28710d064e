"""The disturbance sweep in a recording, on ``sim_time``:
``/sweep/<disturbed joint>/<controller>/<magnitude>Nm[_seed<k>]/error_deg/<joint>``
(right leg) and ``.../torque_nm/<disturbed joint>``, with a tab per disturbed joint."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import rerun as rr
import rerun.blueprint as rrb

from sts_repro.joints import JOINTS
from sts_repro.logging.recording import APPLICATION_ID, recording
from sts_repro.logging.scene import SIM_TIME
from sts_repro.logging.series import log_series, require_shape, series_color


def write_sweep_recording(
    path: str | os.PathLike[str],
    cells: Sequence[Mapping[str, Any]],
    *,
    application_id: str = APPLICATION_ID,
) -> Path:
    """One ``.rrd`` of the disturbance sweep: per cell, the right leg's tracking error of
    every joint and the disturbed joint's torque, on ``sim_time``.

    Each cell maps ``controller``, ``disturbed_joint``, ``magnitude_nm``, ``seed`` (None for
    an unscheduled controller), ``t`` (K,), ``error_deg`` (K, 2, 3) and ``torque_nm``
    (K, 2, 3). The default blueprint has a tab per disturbed joint with one view per
    controller, all magnitudes overlaid.
    """
    by_tab: dict[str, set[str]] = {}
    with recording(path, application_id=application_id) as rec:
        for cell in cells:
            joint_hit = str(cell["disturbed_joint"])
            controller = str(cell["controller"])
            label = f"{float(cell['magnitude_nm']):g}Nm" + (
                "" if cell["seed"] is None else f"_seed{cell['seed']}"
            )
            t = require_shape("t", cell["t"], (None,), label).astype(float)
            error = require_shape("error_deg", cell["error_deg"], (t.size, 2, 3), label)
            torque = require_shape("torque_nm", cell["torque_nm"], (t.size, 2, 3), label)
            time = rr.TimeColumn(SIM_TIME, duration=t)
            root = f"/sweep/{joint_hit}/{controller}/{label}"
            shade = series_color(int(float(cell["magnitude_nm"]) // 3))
            for j, joint in enumerate(JOINTS):
                log_series(
                    rec,
                    f"{root}/error_deg/{joint}",
                    time,
                    error[:, 0, j],
                    name=f"{label} {joint} error",
                    color=shade,
                )
            hit = JOINTS.index(joint_hit)
            log_series(
                rec,
                f"{root}/torque_nm/{joint_hit}",
                time,
                torque[:, 0, hit],
                name=f"{label} {joint_hit} torque",
                color=shade,
            )
            by_tab.setdefault(joint_hit, set()).add(controller)
        tabs = [
            rrb.Vertical(
                *[
                    rrb.TimeSeriesView(
                        origin=f"/sweep/{joint_hit}/{controller}",
                        name=f"{controller}: errors under a {joint_hit} disturbance (deg)",
                    )
                    for controller in sorted(controllers)
                ],
                name=f"{joint_hit} disturbed",
            )
            for joint_hit, controllers in sorted(by_tab.items())
        ]
        rec.send_blueprint(rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True))
    return Path(path)
