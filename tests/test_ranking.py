"""The ranking on planted data: its sort rule, the failure flag in a row, the recorded
rises' column with and without ``rise``, the peak torque against the floor."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sts_repro.report.ranking import ranking, ranking_markdown
from sts_repro.report.tables import prepare_metrics
from sts_repro.report.uncertainty import RESULTS_COLUMNS

JOINT_NAMES = ("hip", "knee", "ankle")


def metric_rows(controller, rmse, peak=(50.0, 40.0, 30.0), diverged=False, rise=None, seed=None):
    """One run's four rows (three joints and their average) of ``metrics.csv``."""
    rows = []
    for joint, value, torque in zip(JOINT_NAMES, (rmse,) * 3, peak, strict=True):
        rows.append({"joint": joint, "rmse_deg": value, "peak_torque_nm": torque})
    rows.append({"joint": "average", "rmse_deg": rmse, "peak_torque_nm": float(np.mean(peak))})
    common = {"controller": controller, "seed": seed, "diverged": diverged, "rise": rise}
    filler = {"mae_deg": 0.0, "peak_error_deg": 0.0, "rms_torque_nm": 1.0}
    return [{**common, **filler, **row} for row in rows]


def metrics_of(*runs, with_rise=True):
    frame = pd.DataFrame([row for run in runs for row in run])
    if not with_rise:
        frame = frame.drop(columns=["rise"])
    return prepare_metrics(frame)


def study_rows(controller, axis, failed, rmse=0.2, ladder=None):
    """``results.csv`` average rows of one controller on one axis, one run per entry of
    ``failed``; ``ladder``: the magnitudes (Nm) of a disturbance ladder's runs."""
    rows = []
    for i, fails in enumerate(failed):
        magnitude = None if ladder is None else ladder[i]
        rows.append(
            {
                "controller": controller,
                "seed": None,
                "axis": axis,
                "level": f"l{i}",
                "subject_id": "nominal",
                "joint": "average",
                "rmse_deg": rmse,
                "peak_error_deg": 0.0,
                "rms_torque_nm": 1.0,
                "peak_torque_nm": 1.0,
                "torque_step_nm": 0.1,
                "diverged": False,
                "diverged_time_s": np.nan,
                "failed": fails,
                "disturbed_joint": None if ladder is None else "hip",
                "disturbed_sides": None if ladder is None else "right",
                "magnitude_nm": magnitude,
            }
        )
    return rows


def results_of(*groups):
    frame = pd.DataFrame([row for group in groups for row in group])
    assert set(RESULTS_COLUMNS) <= set(frame.columns)
    return frame


@pytest.fixture()
def planted():
    """Four controllers: ``careful`` and ``steady`` never fail (steady tracks better),
    ``fragile`` tracks best but fails half the friction runs, ``lost`` tracks best of all
    but diverged on the default rise."""
    metrics = metrics_of(
        metric_rows("careful", 0.5),
        metric_rows("fragile", 0.1),
        metric_rows("lost", 0.01, diverged=True),
        metric_rows("steady", 0.3),
    )
    results = results_of(
        *(study_rows(c, "friction", [False, False]) for c in ("careful", "steady", "lost")),
        study_rows("fragile", "friction", [True, False], rmse=0.05),
    )
    return metrics, results


def test_the_sort_rule_puts_nominal_failures_last_then_study_failures_then_rmse(planted):
    metrics, results = planted
    table = ranking(metrics, results=results)
    assert list(table["controller"]) == ["steady", "careful", "fragile", "lost"]
    assert list(table["rank"]) == [1, 2, 3, 4]


def test_a_controller_not_in_the_study_comes_after_those_in_it(planted):
    metrics, results = planted
    metrics = pd.concat([metrics, metrics_of(metric_rows("newcomer", 0.001))], ignore_index=True)
    table = ranking(metrics, results=results)
    # The best RMSE of all, but no study evidence: after every controller the study ran.
    assert list(table["controller"]) == ["steady", "careful", "fragile", "newcomer", "lost"]
    assert np.isnan(table.set_index("controller").loc["newcomer", "friction_failure_rate"])


def test_every_failure_is_named_in_its_row(planted):
    metrics, results = planted
    robustness = pd.DataFrame(
        [
            {"controller": "careful", "seed": pd.NA, "disturbed_joint": "knee", "joint": "knee"}
            | {"magnitude_nm": m, "rmse_deg": 0.1, "peak_error_deg": 0.1, "diverged": m >= 9}
            | {"diverged_time_s": np.nan}
            for m in (0.0, 9.0, 12.0)
        ]
    )
    from sts_repro.report.tables import prepare_robustness

    table = ranking(metrics, results=results, robustness=prepare_robustness(robustness))
    by = table.set_index("controller")
    assert by.loc["steady", "fails"] == ""
    assert by.loc["fragile", "fails"] == "friction 50 %"
    assert by.loc["lost", "fails"] == "default rise"
    assert by.loc["careful", "fails"] == "sweep from 9 Nm (knee)"
    assert (by.loc["careful", "first_failure_nm"], by.loc["careful", "first_failure_at"]) == (
        9.0,
        "knee",
    )
    assert np.isnan(by.loc["steady", "first_failure_nm"])
    # A sweep failure does not move careful: the rule reads the nominal task and the study.
    assert list(table["controller"]) == ["steady", "careful", "fragile", "lost"]
    markdown = ranking_markdown(table)
    lines = {line.split(" | ")[1]: line for line in markdown.splitlines() if line.startswith("| ")}
    assert "FAILS: default rise" in lines["lost"]
    assert "FAILS: friction 50 %" in lines["fragile"] and "50 % / 0.050" in lines["fragile"]
    assert lines["steady"].endswith("| none |")


def test_the_ladders_first_failure_is_its_smallest_failing_magnitude():
    metrics = metrics_of(metric_rows("pd", 0.2))
    results = results_of(
        study_rows("pd", "disturbance", [False, True, True], ladder=[12.0, 25.0, 50.0])
    )
    row = ranking(metrics, results=results).iloc[0]
    assert (row["first_failure_nm"], row["first_failure_at"]) == (25.0, "hip (right)")
    assert "| 25 Nm, hip (right) |" in ranking_markdown(ranking(metrics, results=results))
    assert row["fails"] == "disturbance 67 %"
    assert np.isnan(row["study_failure_rate"])  # the ladder is not the sort's failure rate


def test_recorded_rises_are_averaged_and_absent_ones_read_na():
    runs = (
        metric_rows("pid", 0.2),
        metric_rows("pid", 0.4, rise=1),
        metric_rows("pid", 0.8, rise=2, diverged=True),
    )
    row = ranking(metrics_of(*runs)).iloc[0]
    assert row["rmse_default_deg"] == pytest.approx(0.2)
    assert row["rmse_rises_deg"] == pytest.approx(0.6)
    assert row["n_rises"] == 2 and row["fails"] == "1/2 recorded rises"
    without = ranking(metrics_of(metric_rows("pid", 0.2), with_rise=False))
    assert np.isnan(without.iloc[0]["rmse_rises_deg"])
    assert "| 0.200 | n/a |" in ranking_markdown(without)


def test_peak_torque_is_read_against_the_floor_joint_by_joint():
    metrics = metrics_of(metric_rows("pid", 0.2, peak=(60.0, 90.0, 10.0)))
    floor = pd.DataFrame(
        {"joint": list(JOINT_NAMES), "rms_torque_nm": 1.0, "peak_torque_nm": [30.0, 90.0, 2.0]}
    )
    row = ranking(metrics, floor=floor, torque_steps={"pid": 0.25}).iloc[0]
    assert row["peak_torque_nm"] == 90.0
    assert row["peak_over_floor"] == pytest.approx(5.0)  # the ankle: 10 / 2
    assert row["torque_step_nm"] == 0.25
