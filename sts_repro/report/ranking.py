"""The ranking: one row per controller the run evaluated, every failure named in its row.

Columns, each from its artifact (``n/a`` where the artifact, or the controller in it, is
missing):

- ``rmse_default_deg``: the average RMSE (the three joints' mean; a seeded controller's
  mean over its seeds) on the default rise, ``metrics.csv``'s rows without a ``rise``;
- ``rmse_rises_deg``: the mean over the recorded rises of the same, its rows with a
  ``rise`` (``n/a`` without that column or such rows);
- ``peak_torque_nm`` and ``peak_over_floor``: the largest joint's peak torque, and the
  largest ratio of a joint's peak to the torque floor's (the torque the reference needs,
  :mod:`sts_repro.report.torque_floor`);
- ``torque_step_nm``: the smoothness, mean ``|tau(k) - tau(k-1)|`` per 1 kHz tick
  (:func:`~sts_repro.evaluation.metrics.torque_step_nm`, joints and legs pooled; seeds
  averaged) of its evaluation runs;
- per axis of the uncertainty study (``results.csv``): ``<axis>_failure_rate`` and
  ``<axis>_rmse_median_deg`` over the axis's runs (every level, subject and seed);
- ``first_failure_nm`` and ``first_failure_at``: the smallest disturbance (Nm) at which
  a run failed, one that diverged in the sweep (``robustness.csv``) or failed on the
  study's disturbance ladder, and its joint (and legs); NaN and empty when none did;
- ``fails``: where it failed: the evaluation (default rise, recorded rises), the sweep,
  each axis of the study. Empty only when it failed nowhere it ran.

The order is :data:`RANK_RULE`, lexicographic; there is no single score, so a
failure is never averaged away.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sts_repro.artifacts import write_csv, write_text
from sts_repro.evaluation.metrics import torque_step_nm
from sts_repro.joints import JOINTS
from sts_repro.report.tables import fmt, markdown_table
from sts_repro.report.uncertainty import _ladder, failure_magnitudes, prepare_results

RANK_RULE: tuple[str, ...] = (
    "a controller whose run diverged on the default rise or a recorded rise comes after "
    "every one that finished them",
    "then the lower failure rate over the uncertainty study's runs off the disturbance "
    "ladder (a controller not in the study after those in it)",
    "then the lower average RMSE on the default rise (on the recorded rises when there is "
    "no default rise)",
    "then the name",
)
"""The ranking's sort rule, in order of precedence."""

NOT_AVAILABLE = "n/a"


def _average_rows(metrics: pd.DataFrame) -> pd.DataFrame:
    """The ``average`` rows of a controller's runs (a seeded one's seed-mean rows)."""
    return metrics[(metrics["joint"] == "average") & metrics["seed"].isna()]


def _rises(metrics: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(default rise rows, recorded rise rows)`` of ``metrics``."""
    if "rise" not in metrics.columns:
        return metrics, metrics.iloc[0:0]
    recorded = metrics["rise"].notna()
    return metrics[~recorded], metrics[recorded]


def evaluation_columns(
    metrics: pd.DataFrame, floor: pd.DataFrame | None, torque_steps: Mapping[str, float]
) -> pd.DataFrame:
    """Per controller of ``metrics`` (prepared, :func:`~sts_repro.report.tables.prepare_metrics`):
    the RMSE on the default and the recorded rises, the peak torque against the floor
    (``floor``: the floor's rows, or None), the torque step of ``torque_steps`` and
    whether a run diverged on either kind of rise."""
    default, recorded = _rises(metrics)
    floor_peak = None if floor is None else floor.set_index("joint")["peak_torque_nm"]
    records = []
    for controller in dict.fromkeys(metrics["controller"]):
        own = default[default["controller"] == controller]
        rises = recorded[recorded["controller"] == controller]
        rise_means = _average_rows(rises)
        joints = own[own["seed"].isna() & own["joint"].isin(JOINTS)].set_index("joint")
        peaks = joints["peak_torque_nm"] if len(joints) else pd.Series(dtype=float)
        ratio = np.nan
        if floor_peak is not None and len(peaks):
            ratio = float(max(peaks[j] / floor_peak[j] for j in peaks.index if j in floor_peak))
        records.append(
            {
                "controller": controller,
                "rmse_default_deg": float(_average_rows(own)["rmse_deg"].mean()),
                "rmse_rises_deg": float(rise_means["rmse_deg"].mean()),
                "n_rises": int(rise_means["rise"].nunique()) if len(rise_means) else 0,
                "peak_torque_nm": float(peaks.max()) if len(peaks) else np.nan,
                "peak_over_floor": ratio,
                "torque_step_nm": float(torque_steps.get(controller, np.nan)),
                "default_diverged": bool(own["diverged"].any()),
                "rises_diverged": int(rise_means["diverged"].sum()),
            }
        )
    return pd.DataFrame(records)


def study_columns(results: pd.DataFrame) -> pd.DataFrame:
    """Per controller of ``results.csv``: ``<axis>_failure_rate`` and
    ``<axis>_rmse_median_deg`` per axis, the failure rate off the ladder
    (``study_failure_rate``) and the ladder's smallest failing magnitude."""
    runs = prepare_results(results)
    runs = runs[runs["joint"] == "average"]
    off_ladder = runs[~_ladder(runs)]
    records = []
    for controller, group in runs.groupby("controller", sort=False):
        record = {"controller": controller}
        for axis, on_axis in group.groupby("axis", sort=False):
            record[f"{axis}_failure_rate"] = float(on_axis["failed"].mean())
            record[f"{axis}_rmse_median_deg"] = float(np.nanmedian(on_axis["rmse_deg"]))
        own = off_ladder[off_ladder["controller"] == controller]
        record["study_failure_rate"] = float(own["failed"].mean()) if len(own) else np.nan
        records.append(record)
    frame = pd.DataFrame(records)
    magnitudes = failure_magnitudes(results)
    failing = magnitudes[pd.to_numeric(magnitudes["failure_magnitude_nm"]).notna()]
    first = {}
    for row in failing.sort_values("failure_magnitude_nm").itertuples():
        first.setdefault(
            row.controller,
            (row.failure_magnitude_nm, f"{row.disturbed_joint} ({row.disturbed_sides})"),
        )
    frame["ladder_failure"] = frame["controller"].map(first)
    return frame


def sweep_failures(robustness: pd.DataFrame) -> dict[str, tuple[float, str]]:
    """Per controller of ``robustness.csv`` (prepared) that diverged: the smallest
    magnitude (Nm) and the disturbed joint of a diverged run."""
    diverged = robustness[robustness["diverged"]].sort_values("magnitude_nm")
    first: dict[str, tuple[float, str]] = {}
    for row in diverged.itertuples():
        first.setdefault(row.controller, (float(row.magnitude_nm), f"{row.disturbed_joint}"))
    return first


def _where_it_fails(row: Mapping, axes: Sequence[str], sweep_first) -> str:
    places = []
    if row.get("default_diverged"):
        places.append("default rise")
    if row.get("rises_diverged"):
        places.append(f"{row['rises_diverged']}/{row['n_rises']} recorded rises")
    if sweep_first is not None:
        places.append(f"sweep from {sweep_first[0]:g} Nm ({sweep_first[1]})")
    for axis in axes:
        rate = row.get(f"{axis}_failure_rate", np.nan)
        if np.isfinite(rate) and rate > 0:
            places.append(f"{axis} {100 * rate:.0f} %")
    return ", ".join(places)


def ranking(
    metrics: pd.DataFrame,
    floor: pd.DataFrame | None = None,
    torque_steps: Mapping[str, float] | None = None,
    robustness: pd.DataFrame | None = None,
    results: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """One row per controller of ``metrics`` (prepared), in :data:`RANK_RULE`'s order,
    with the columns of the module docstring and ``rank`` (1 first)."""
    frame = evaluation_columns(metrics, floor, torque_steps or {})
    axes: list[str] = []
    if results is not None:
        axes = list(dict.fromkeys(prepare_results(results)["axis"]))
        frame = frame.merge(study_columns(results), on="controller", how="left")
    else:
        frame["study_failure_rate"] = np.nan
        frame["ladder_failure"] = None
    sweep = {} if robustness is None else sweep_failures(robustness)
    firsts, fails = [], []
    for row in frame.to_dict("records"):
        found = (sweep.get(row["controller"]), row.get("ladder_failure"))
        candidates = [c for c in found if isinstance(c, tuple)]
        firsts.append(min(candidates, key=lambda c: c[0]) if candidates else (np.nan, ""))
        fails.append(_where_it_fails(row, axes, sweep.get(row["controller"])))
    frame["first_failure_nm"] = [magnitude for magnitude, _ in firsts]
    frame["first_failure_at"] = [where for _, where in firsts]
    frame["fails"] = fails
    rmse = frame["rmse_default_deg"].where(
        frame["rmse_default_deg"].notna(), frame["rmse_rises_deg"]
    )
    frame = frame.assign(
        _nominal=frame["default_diverged"] | (frame["rises_diverged"] > 0),
        _study=frame["study_failure_rate"].fillna(np.inf),
        _rmse=rmse.fillna(np.inf),
    ).sort_values(["_nominal", "_study", "_rmse", "controller"], kind="stable")
    frame = frame.drop(columns=["_nominal", "_study", "_rmse", "ladder_failure"])
    frame.insert(0, "rank", np.arange(1, len(frame) + 1))
    return frame.reset_index(drop=True)


def _rate_and_median(row: Mapping, axis: str) -> str:
    rate = row.get(f"{axis}_failure_rate", np.nan)
    if not np.isfinite(rate):
        return NOT_AVAILABLE
    return f"{100 * rate:.0f} % / {fmt(row[f'{axis}_rmse_median_deg'])}"


def _first_failure(row: Mapping) -> str:
    if not np.isfinite(row["first_failure_nm"]):
        return NOT_AVAILABLE
    return f"{row['first_failure_nm']:g} Nm, {row['first_failure_at']}"


def _value(value: float, digits: int = 3) -> str:
    return NOT_AVAILABLE if not np.isfinite(value) else fmt(value, digits)


def ranking_markdown(table: pd.DataFrame) -> str:
    """The ranking as a Markdown table with its rule; a controller that failed anywhere
    reads "FAILS: <where>" in its row."""
    axes = [c.removesuffix("_failure_rate") for c in table.columns if c.endswith("_failure_rate")]
    axes = [a for a in axes if a != "study"]
    header = [
        "#",
        "Controller",
        "RMSE default rise (deg)",
        "RMSE recorded rises (deg)",
        "Peak torque (Nm)",
        "Peak / floor",
        "|Δτ| per tick (Nm)",
        *(f"{axis}: failed / median RMSE (deg)" for axis in axes),
        "First failure (disturbance)",
        "Failures",
    ]
    rows = []
    for row in table.to_dict("records"):
        rises = _value(row["rmse_rises_deg"])
        if row["n_rises"]:
            rises += f" ({row['n_rises']} rises)"
        rows.append(
            [
                str(row["rank"]),
                row["controller"],
                _value(row["rmse_default_deg"]),
                rises,
                _value(row["peak_torque_nm"], 1),
                _value(row["peak_over_floor"], 2),
                _value(row["torque_step_nm"], 3),
                *(_rate_and_median(row, axis) for axis in axes),
                _first_failure(row),
                f"FAILS: {row['fails']}" if row["fails"] else "none",
            ]
        )
    rule = "; ".join(f"({i}) {text}" for i, text in enumerate(RANK_RULE, start=1))
    return (
        "**Ranking of every controller of the run.** Sorted by: "
        + rule
        + ". No score combines the columns: a failure anywhere is named in the last column. "
        "Peak / floor: the largest ratio of a joint's peak torque to the torque the "
        "reference needs there. n/a: not run or no artifact.\n\n"
        + markdown_table(header, rows, left=2)
    )


def torque_steps(runs: Sequence) -> dict[str, float]:
    """Per controller of ``runs`` (:class:`~sts_repro.evaluation.rollout.Rollout`), the
    torque step over the joints, averaged over its runs (its seeds)."""
    steps: dict[str, list[float]] = {}
    for run in runs:
        steps.setdefault(run.controller, []).append(float(np.mean(torque_step_nm(run.torque))))
    return {controller: float(np.mean(values)) for controller, values in steps.items()}


def write_ranking(table: pd.DataFrame, out_dir: str | Path) -> list[Path]:
    """``ranking.csv`` and ``ranking.md`` into ``out_dir``."""
    out_dir = Path(out_dir)
    return [
        write_csv(out_dir / "ranking.csv", table),
        write_text(out_dir / "ranking.md", ranking_markdown(table)),
    ]
