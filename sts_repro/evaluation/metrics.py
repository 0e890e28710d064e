"""The paper's performance metrics (Table 4), per joint, over a recorded rollout.

With ``e(k)`` the tracking error in degrees and ``tau(k)`` the applied torque over the
``N`` samples of a run (both legs pooled, since the paper's motion is symmetric):

.. math::

    \\mathrm{MAE} = \\frac{1}{N}\\sum_k |e(k)|, \\quad
    \\mathrm{RMSE} = \\sqrt{\\frac{1}{N}\\sum_k e(k)^2}, \\quad
    e_{peak} = \\max_k |e(k)|,

    \\tau_{RMS} = \\sqrt{\\frac{1}{N}\\sum_k \\tau(k)^2}, \\quad
    \\tau_{peak} = \\max_k |\\tau(k)|.

A controller evaluated over several trained seeds (the proposed one) has one row per
seed and, per joint, an aggregate row (``seed`` empty) holding the mean over its seeds;
every table takes its mean and its 95 % confidence interval over seeds (Student t) from
:func:`seed_statistics`, the one place that interval is computed.

Besides Table 4's metrics, each run's rows carry ``cop_outside_s``: the time the
centre of pressure of the feet spent off their soles (or the feet pulled on the floor),
the run's ground-contact validity (:mod:`sts_repro.ground`); NaN when not found.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy import stats

from sts_repro.joints import JOINTS

if TYPE_CHECKING:
    from sts_repro.evaluation.rollout import Rollout

METRIC_COLUMNS: tuple[str, ...] = (
    "rmse_deg",
    "mae_deg",
    "peak_error_deg",
    "rms_torque_nm",
    "peak_torque_nm",
)
METRICS_CSV_COLUMNS: tuple[str, ...] = (
    "controller",
    "rise",
    "seed",
    "joint",
    *METRIC_COLUMNS,
    "diverged",
    "diverged_time_s",
    "cop_outside_s",
)
"""The columns of ``metrics.csv``: one row per run and joint (hip, knee, ankle, average);
``rise`` is the recorded rise the run tracked (empty for a single reference)."""
ROBUSTNESS_COLUMNS: tuple[str, ...] = (
    "controller",
    "seed",
    "disturbed_joint",
    "magnitude_nm",
    "joint",
    "rmse_deg",
    "peak_error_deg",
    "diverged",
    "diverged_time_s",
)
"""The columns of ``robustness.csv``: one row per sweep run (cell and seed) and joint."""
SEED_STATISTICS_COLUMNS: tuple[str, ...] = (
    "metric",
    "mean",
    "std",
    "n",
    "ci95_half",
    "ci95_low",
    "ci95_high",
)
"""The columns :func:`seed_statistics` adds to its grouping columns."""
CONFIDENCE = 0.95
"""The confidence level of every interval over seeds in the report."""


def t_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Student-t confidence interval of the mean of ``values`` (NaN ignored).

    .. math:: \\bar x \\pm t_{1 - \\alpha/2,\\, n - 1}\\, s / \\sqrt{n}

    with ``s`` the sample standard deviation (ddof = 1), from ``scipy.stats.t.interval``
    and ``scipy.stats.sem``. Fewer than two finite values have no interval: ``(nan, nan)``.
    Equal values give the zero-width interval at their value.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2:
        return np.nan, np.nan
    mean, sem = float(np.mean(x)), float(stats.sem(x))
    if sem == 0.0:
        return mean, mean
    low, high = stats.t.interval(confidence, x.size - 1, loc=mean, scale=sem)
    return float(low), float(high)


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


def torque_step_nm(torque: np.ndarray) -> np.ndarray:
    """(3,) mean ``|tau(k) - tau(k - 1)|`` per tick of each joint, both legs pooled, from
    the first command on (tick 0 precedes it): the torque's smoothness."""
    commanded = np.asarray(torque, dtype=float)[1:]
    if len(commanded) < 2:
        return np.full(3, np.nan)
    return np.abs(np.diff(commanded, axis=0)).mean(axis=(0, 1))


def rollout_metrics(rollout: Rollout) -> list[dict]:
    """Rows of :data:`METRICS_CSV_COLUMNS` for hip, knee, ankle and average.

    The ``average`` row is the mean of the three joints' values (the paper's "Average").
    The torque at tick 0 (before the first command) is left out.
    """
    error_deg = np.rad2deg(rollout.error)
    run = {"controller": rollout.controller, "rise": None, "seed": rollout.seed}
    rows = []
    for j, joint in enumerate(JOINTS):
        values = tracking_metrics(error_deg[1:, :, j], rollout.torque[1:, :, j])
        rows.append({**run, "joint": joint, **values})
    average = {c: float(np.mean([r[c] for r in rows])) for c in METRIC_COLUMNS}
    rows.append({**run, "joint": "average", **average})
    cop_outside_s = np.nan if rollout.cop is None else rollout.cop.seconds_outside
    for row in rows:
        row["diverged"] = bool(rollout.diverged)
        row["diverged_time_s"] = rollout.diverged_time_s
        row["cop_outside_s"] = cop_outside_s
    return rows


def seed_statistics(
    rows: pd.DataFrame, metrics: Sequence[str], by: Sequence[str] = ()
) -> pd.DataFrame:
    """Mean, sample standard deviation, count and 95 % confidence interval over seeds.

    Each row of ``rows`` is one seed's run; within a group (rows equal in ``by``, in
    the order the groups first appear) the finite values of each metric are the
    samples: ``mean`` is their mean, ``std`` their sample standard deviation (ddof = 1,
    NaN for fewer than two), ``n`` their number, and ``ci95_low``, ``ci95_high`` the
    Student-t interval of the mean (:func:`t_interval`), ``ci95_half`` its half-width
    :math:`t_{0.975,\\,n-1}\\, s/\\sqrt{n}`; all three NaN for fewer than two seeds (no
    interval can be given).

    Parameters
    ----------
    rows : one row per seed (and group), holding ``metrics`` and ``by``.
    metrics : the columns to summarise.
    by : the grouping columns (none: all rows are one group).

    Returns
    -------
    DataFrame with the columns ``*by`` and :data:`SEED_STATISTICS_COLUMNS`, one row per
    group and metric.
    """
    groups = rows.groupby(list(by), sort=False) if by else [((), rows)]
    records = []
    for key, group in groups:
        for metric in metrics:
            values = group[metric].to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            n = len(values)
            low, high = t_interval(values)
            records.append(
                {
                    **dict(zip(by, key, strict=True)),
                    "metric": metric,
                    "mean": float(np.mean(values)) if n else np.nan,
                    "std": float(np.std(values, ddof=1)) if n > 1 else np.nan,
                    "n": n,
                    "ci95_half": 0.5 * (high - low),
                    "ci95_low": low,
                    "ci95_high": high,
                }
            )
    return pd.DataFrame(records, columns=[*by, *SEED_STATISTICS_COLUMNS])


def seed_mean_rows(seed_rows: Sequence[Mapping]) -> list[dict]:
    """The aggregate rows of a controller evaluated over seeds.

    Per controller and joint of ``seed_rows`` (rows of :func:`rollout_metrics`, one
    set per seed): every metric's mean over the seeds, ``seed`` None, ``diverged`` when
    any seed diverged, at the earliest time; ``cop_outside_s`` the mean over seeds.
    """
    frame = pd.DataFrame(list(seed_rows))
    rows = []
    for (controller, joint), group in frame.groupby(["controller", "joint"], sort=False):
        means = seed_statistics(group, METRIC_COLUMNS).set_index("metric")["mean"]
        row = {"controller": controller, "rise": None, "seed": None, "joint": joint}
        row.update({metric: float(means[metric]) for metric in METRIC_COLUMNS})
        row["diverged"] = bool(group["diverged"].any())
        times = group["diverged_time_s"].dropna()
        row["diverged_time_s"] = float(times.min()) if len(times) else None
        row["cop_outside_s"] = float(group["cop_outside_s"].mean())
        rows.append(row)
    return rows
