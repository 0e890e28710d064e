"""The rows of metrics.csv: what a run's rows carry besides Table 4's numbers, and the
aggregate row of a controller over its seeds (the mean of each metric, the divergence
of any seed at the earliest time)."""

import warnings
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from sts_repro.evaluation.metrics import (
    METRIC_COLUMNS,
    METRICS_CSV_COLUMNS,
    SEED_STATISTICS_COLUMNS,
    rollout_metrics,
    seed_mean_rows,
    seed_statistics,
    tracking_metrics,
)
from sts_repro.evaluation.rollout import Rollout
from sts_repro.joints import JOINTS


def run(controller="pid", seed=None, diverged_time_s=None, cop=None, n=50):
    t = np.arange(n) * 1e-3
    q_ref = np.zeros((n, 3))
    q = np.zeros((n, 2, 3))
    q[:, 0, :] = np.deg2rad(np.linspace(0.0, 1.0, n))[:, None] * np.array([1.0, 2.0, 3.0])
    torque = np.ones((n, 2, 3))
    torque[0] = 1000.0  # before the first command: never counted
    torque[1] = 7.0  # the first command: the peak
    return Rollout(
        controller=controller,
        t=t,
        q=q,
        q_ref=q_ref,
        torque=torque,
        qpos=np.zeros((n, 4)),
        phase=np.zeros(n, dtype=int),
        gain_scale=None,
        diverged=diverged_time_s is not None,
        diverged_time_s=diverged_time_s,
        seed=seed,
        cop=cop,
    )


def test_rollout_rows_carry_the_run_its_divergence_and_the_cop_time():
    rows = rollout_metrics(run("smc", seed=3, diverged_time_s=0.25))
    assert [r["joint"] for r in rows] == [*JOINTS, "average"]
    for row in rows:
        assert set(row) == set(METRICS_CSV_COLUMNS)
        assert (row["controller"], row["seed"]) == ("smc", 3)
        assert row["diverged"] is True and row["diverged_time_s"] == 0.25
        assert np.isnan(row["cop_outside_s"])
    outside = rollout_metrics(run(cop=SimpleNamespace(seconds_outside=0.125)))
    assert [r["cop_outside_s"] for r in outside] == [0.125] * 4
    assert all(r["diverged"] is False and r["diverged_time_s"] is None for r in outside)


def test_rollout_rows_leave_out_tick_0_and_average_the_joints():
    rollout = run()
    rows = rollout_metrics(rollout)
    for j, row in enumerate(rows[:3]):
        expected = tracking_metrics(np.rad2deg(rollout.error[1:, :, j]), rollout.torque[1:, :, j])
        assert {c: row[c] for c in METRIC_COLUMNS} == pytest.approx(expected, rel=1e-12)
        assert row["peak_torque_nm"] == 7.0  # tick 1 counted, tick 0 not
    for c in METRIC_COLUMNS:
        assert rows[3][c] == pytest.approx(np.mean([r[c] for r in rows[:3]]), rel=1e-12)


def seed_rows():
    """Two seeds of smc, then two of lqr (not the alphabetical order), seed 1 of lqr
    diverged at 0.5 s and seed 0 at 0.25 s."""
    rows = []
    for controller, times in (("smc", (None, None)), ("lqr", (0.25, 0.5))):
        for seed, when in enumerate(times):
            cop = SimpleNamespace(seconds_outside=0.1 * (seed + 1))
            rows += rollout_metrics(run(controller, seed, when, cop, n=50 + 10 * seed))
    return rows


def test_seed_mean_rows_are_the_mean_over_seeds_per_controller_and_joint():
    per_seed = seed_rows()
    means = seed_mean_rows(per_seed)
    assert [(r["controller"], r["joint"]) for r in means] == [
        (c, j) for c in ("smc", "lqr") for j in (*JOINTS, "average")
    ]
    frame = pd.DataFrame(per_seed)
    for row in means:
        assert row["seed"] is None
        assert set(row) == {"controller", "rise", "seed", "joint", *METRIC_COLUMNS, "diverged"} | {
            "diverged_time_s",
            "cop_outside_s",
        }
        group = frame[(frame["controller"] == row["controller"]) & (frame["joint"] == row["joint"])]
        assert len(group) == 2
        for c in METRIC_COLUMNS:
            assert row[c] == pytest.approx(group[c].mean(), rel=1e-12)
            # Not the max or the first: the seeds differ in every metric.
            assert group[c].min() < row[c] < group[c].max() or group[c].nunique() == 1
        assert row["cop_outside_s"] == pytest.approx(0.15)
    smc, lqr = means[0], means[4]
    assert smc["diverged"] is False and smc["diverged_time_s"] is None
    assert lqr["diverged"] is True and lqr["diverged_time_s"] == 0.25


def test_one_diverged_seed_marks_the_aggregate_diverged():
    rows = rollout_metrics(run("pid", 0)) + rollout_metrics(run("pid", 1, diverged_time_s=0.5))
    means = seed_mean_rows(rows)
    assert all(r["diverged"] is True and r["diverged_time_s"] == 0.5 for r in means)


def test_no_samples_is_refused_by_name():
    with pytest.raises(ValueError, match="^no samples to compute metrics over$"):
        tracking_metrics(np.zeros((0, 2)), np.zeros((0, 2)))


def test_seed_statistics_keep_the_groups_in_the_order_they_appear():
    rows = pd.DataFrame(
        {"magnitude_nm": [6.0, 0.0, 6.0, 3.0, 0.0], "rmse_deg": [1.0, 2.0, 3.0, 4.0, 6.0]}
    )
    stats = seed_statistics(rows, ["rmse_deg"], by=("magnitude_nm",))
    assert list(stats.columns) == ["magnitude_nm", *SEED_STATISTICS_COLUMNS]
    assert list(stats["magnitude_nm"]) == [6.0, 0.0, 3.0]
    assert list(stats["mean"]) == [2.0, 4.0, 4.0]
    assert list(stats["n"]) == [2, 2, 1]


def test_seed_statistics_of_too_few_samples_are_nan_without_a_warning():
    rows = pd.DataFrame({"group": ["a", "b", "b"], "rmse_deg": [1.0, np.nan, np.nan]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "mean of empty slice", no "ddof" warning
        stats = seed_statistics(rows, ["rmse_deg"], by=("group",))
    one, none = stats.to_dict("records")
    assert (one["mean"], one["n"]) == (1.0, 1) and np.isnan(one["std"])
    assert none["n"] == 0 and np.isnan(none["mean"]) and np.isnan(none["std"])


def test_seed_statistics_of_no_rows_is_an_empty_frame_with_its_columns():
    rows = pd.DataFrame({"magnitude_nm": [], "rmse_deg": []})
    stats = seed_statistics(rows, ["rmse_deg"], by=("magnitude_nm",))
    assert stats.empty
    assert list(stats.columns) == ["magnitude_nm", *SEED_STATISTICS_COLUMNS]
