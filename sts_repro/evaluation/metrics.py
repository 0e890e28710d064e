"""The paper's performance metrics (Table 4), per joint, over a recorded rollout.

With ``e(k)`` the tracking error in degrees and ``tau(k)`` the applied torque over the
``N`` samples of a run (both legs pooled, since the paper's motion is symmetric):

.. math::

    \\mathrm{MAE} = \\frac{1}{N}\\sum_k |e(k)|, \\quad
    \\mathrm{RMSE} = \\sqrt{\\frac{1}{N}\\sum_k e(k)^2}, \\quad
    e_{peak} = \\max_k |e(k)|,

    \\tau_{RMS} = \\sqrt{\\frac{1}{N}\\sum_k \\tau(k)^2}, \\quad
    \\tau_{peak} = \\max_k |\\tau(k)|.
"""

from __future__ import annotations

import numpy as np

from sts_repro.joints import JOINTS

METRIC_COLUMNS: tuple[str, ...] = (
    "rmse_deg",
    "mae_deg",
    "peak_error_deg",
    "rms_torque_nm",
    "peak_torque_nm",
)


def tracking_metrics(error_deg: np.ndarray, torque_nm: np.ndarray) -> dict[str, float]:
    """Table 4's five metrics of one joint's samples (any shape, pooled)."""
    error_deg = np.asarray(error_deg, dtype=float).ravel()
    torque_nm = np.asarray(torque_nm, dtype=float).ravel()
    if error_deg.size == 0:
        raise ValueError("no samples to compute metrics over")
    return {
        "rmse_deg": float(np.sqrt(np.mean(error_deg**2))),
        "mae_deg": float(np.mean(np.abs(error_deg))),
        "peak_error_deg": float(np.max(np.abs(error_deg))),
        "rms_torque_nm": float(np.sqrt(np.mean(torque_nm**2))),
        "peak_torque_nm": float(np.max(np.abs(torque_nm))),
    }


def rollout_metrics(rollout) -> list[dict]:
    """Rows ``controller, joint, <metrics>, diverged`` for hip, knee, ankle and average.

    The ``average`` row is the mean of the three joints' values (the paper's "Average").
    The torque at tick 0 (before the first command) is left out.
    """
    error_deg = np.rad2deg(rollout.error)
    rows = []
    for j, joint in enumerate(JOINTS):
        values = tracking_metrics(error_deg[1:, :, j], rollout.torque[1:, :, j])
        rows.append({"controller": rollout.controller, "joint": joint, **values})
    average = {c: float(np.mean([r[c] for r in rows])) for c in METRIC_COLUMNS}
    rows.append({"controller": rollout.controller, "joint": "average", **average})
    for row in rows:
        row["diverged"] = bool(rollout.diverged)
        row["diverged_time_s"] = rollout.diverged_time_s
    return rows
