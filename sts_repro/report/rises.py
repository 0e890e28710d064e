"""A recording's Table 8: every controller over the rises of one file.

With ``reference.opensim.rise=all`` the evaluation tracks each rise of a recording as
its own reference. Per rise, a controller's row is its run's (a controller evaluated
over seeds: the mean over its seeds, ``seed_mean_rows``); over the ``n`` rises each
metric is stated as the mean with the half-width of its Student-t 95 % confidence
interval (:func:`~sts_repro.evaluation.metrics.t_interval`, ``n - 1`` degrees of
freedom): the rises are the samples, the recording the population.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sts_repro.artifacts import write_csv, write_text
from sts_repro.evaluation.metrics import METRIC_COLUMNS, t_interval
from sts_repro.report import paper
from sts_repro.report.tables import fmt, markdown_table

PER_RISE_COLUMNS: tuple[str, ...] = (
    "controller",
    "rise",
    "joint",
    *METRIC_COLUMNS,
    "diverged",
    "cop_outside_s",
)
"""The columns of ``table8_rises.csv``: one row per controller, rise and joint."""


def per_rise_rows(metrics: pd.DataFrame) -> pd.DataFrame:
    """Each controller's row per rise and joint: the run's, or its seeds' mean (the
    rows of ``metrics.csv`` whose ``seed`` is empty)."""
    rows = metrics[metrics["rise"].notna() & metrics["seed"].isna()]
    return rows.loc[:, list(PER_RISE_COLUMNS)].reset_index(drop=True)


def over_rises(per_rise: pd.DataFrame) -> pd.DataFrame:
    """Per controller and joint: ``<metric>_mean`` and ``<metric>_ci95_half`` over the
    rises (NaN half-width for one rise), ``n_rises`` and ``n_diverged``."""
    out = []
    for (controller, joint), group in per_rise.groupby(["controller", "joint"], sort=False):
        row = {"controller": controller, "joint": joint, "n_rises": len(group)}
        for metric in METRIC_COLUMNS:
            values = group[metric].to_numpy(dtype=float)
            low, high = t_interval(values)
            row[f"{metric}_mean"] = float(np.mean(values))
            row[f"{metric}_ci95_half"] = 0.5 * (high - low)
        row["n_diverged"] = int(group["diverged"].astype(bool).sum())
        out.append(row)
    return pd.DataFrame(out)


def mean_over_rises(metrics: pd.DataFrame) -> pd.DataFrame:
    """``metrics`` (prepared) with the rows of several recorded rises replaced by their
    mean per controller, seed and joint: the rows the paper's tables take.

    A metric is the mean over the rises, ``diverged`` whether any rise diverged,
    ``diverged_time_s`` the earliest divergence. The confidence interval over the rises
    is :func:`over_rises`'s (``table8.md`` of the evaluation). A frame of one reference
    (no ``rise`` column, or one rise) is returned as it is.
    """
    if "rise" not in metrics.columns or metrics["rise"].dropna().nunique() < 2:
        return metrics
    keys = ["controller", "seed", "joint"]
    averaged = {column: "mean" for column in metrics.columns if column in METRIC_COLUMNS}
    averaged.update(diverged="any", diverged_time_s="min")
    if "cop_outside_s" in metrics.columns:
        averaged["cop_outside_s"] = "mean"
    frame = metrics.groupby(keys, sort=False, dropna=False).agg(averaged).reset_index()
    frame["rise"] = np.nan
    return frame.loc[:, [c for c in metrics.columns if c in frame.columns]]


def rises_table8_markdown(summary: pd.DataFrame, source: str) -> str:
    """Table 8's metrics (RMSE, peak error, RMS and peak torque per joint) as mean ± the
    95 % CI half-width over the rises of ``source``."""
    header = ["Controller", "Joint"] + [paper.METRIC_LABELS[m] for m in paper.TABLE8_METRICS]
    rows = []
    for _, row in summary.iterrows():
        cells = [row["controller"], row["joint"]]
        for metric in paper.TABLE8_METRICS:
            digits = 1 if metric.endswith("_nm") else 3
            text = fmt(row[f"{metric}_mean"], digits)
            if np.isfinite(row[f"{metric}_ci95_half"]):
                text += f" ± {fmt(row[f'{metric}_ci95_half'], digits)}"
            cells.append(text)
        if row["n_diverged"]:
            cells[0] += f" ({row['n_diverged']} diverged)"
        rows.append(cells)
    n = int(summary["n_rises"].max())
    return (
        f"**Table 8 over the {n} rises of {source}.** Mean ± the half-width of the "
        "Student-t 95 % confidence interval over the rises (n - 1 degrees of freedom); "
        "a seeded controller's value per rise is its seeds' mean. Per rise: "
        "`table8_rises.csv`. The proposed controller runs the policies trained on the "
        "default reference, not retrained on these rises: its rows test how they "
        "generalise.\n\n" + markdown_table(header, rows, left=2)
    )


def write_rises_table8(metrics: pd.DataFrame, out_dir: Path, source: str) -> Sequence[Path]:
    """``table8_rises.csv`` (per rise), ``table8_over_rises.csv`` and ``table8.md``."""
    per_rise = per_rise_rows(metrics)
    summary = over_rises(per_rise)
    return [
        write_csv(out_dir / "table8_rises.csv", per_rise),
        write_csv(out_dir / "table8_over_rises.csv", summary),
        write_text(out_dir / "table8.md", rises_table8_markdown(summary, source) + "\n"),
    ]
