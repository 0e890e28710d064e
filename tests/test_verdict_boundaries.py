"""The uncertainty study's verdict at each of its boundaries, on planted data, and every
metric it uses computed on a known signal: the failure of a run, the level summary, the
failure magnitude and the torque step."""

import math

import numpy as np
import pandas as pd
import pytest

from sts_repro.report import uncertainty as study
from sts_repro.report.tables import ReportInputError
from sts_repro.stages.uncertainty import torque_step_nm

RULE = {"proposed": "proposed", "baselines": ["smc", "lqr"], "level_fraction": 0.5}
BOUND_DEG = 2.0


def run_rows(controller, level, subject, joints_rmse, step=1.0, diverged=False, **extra):
    """One run's rows: hip, knee, ankle and their ``average`` (the mean)."""
    rows = []
    for joint, rmse in zip(("hip", "knee", "ankle"), joints_rmse, strict=True):
        rows.append({"joint": joint, "rmse_deg": rmse, "torque_step_nm": step})
    rows.append(
        {"joint": "average", "rmse_deg": float(np.mean(joints_rmse)), "torque_step_nm": step}
    )
    common = {
        "controller": controller,
        "seed": extra.pop("seed", None),
        "axis": extra.pop("axis", "friction"),
        "level": level,
        "subject_id": subject,
        "peak_error_deg": 0.0,
        "rms_torque_nm": 0.0,
        "peak_torque_nm": 0.0,
        "diverged": diverged,
        "diverged_time_s": None,
        "failed": False,
        **extra,
    }
    return pd.DataFrame([{**common, **row} for row in rows])


def results_of(runs):
    return study.with_failure(pd.concat(runs, ignore_index=True), BOUND_DEG)


# ---------------------------------------------------------------------------- failure


@pytest.mark.parametrize(
    ("worst_deg", "diverged", "failed"),
    [
        (BOUND_DEG, False, False),  # at the bound: not above it
        (BOUND_DEG + 1e-9, False, True),
        (0.5, True, True),  # diverged
    ],
)
def test_a_run_fails_above_the_bound_or_when_it_diverged(worst_deg, diverged, failed):
    frame = results_of([run_rows("pid", "none", "s01", [0.1, worst_deg, 0.2], diverged=diverged)])
    assert frame["failed"].tolist() == [failed] * 4
    assert frame["failed"].dtype == bool


def test_a_run_without_an_rmse_fails():
    frame = results_of([run_rows("pid", "none", "s01", [float("nan")] * 3)])
    assert frame["failed"].tolist() == [True] * 4


def test_the_average_row_does_not_decide_the_failure():
    # The mean of three joints under the bound with one above it: the run fails; a run
    # whose planted average is above the bound with its joints under it does not.
    frame = results_of([run_rows("pid", "none", "s01", [2.5, 0.1, 0.1])])
    assert frame["failed"].all()
    rows = run_rows("pid", "none", "s01", [1.0, 1.0, 1.0])
    rows.loc[rows["joint"] == "average", "rmse_deg"] = 9.0
    assert not study.with_failure(rows, BOUND_DEG)["failed"].any()


@pytest.mark.parametrize("differ", ["controller", "seed", "axis", "level", "subject_id"])
def test_each_run_fails_on_its_own(differ):
    # Two runs alike but for one key: only the bad one fails.
    good = run_rows("pid", "none", "s01", [0.1, 0.1, 0.1], seed=0)
    bad = run_rows("pid", "none", "s01", [0.1, 3.0, 0.1], seed=0)
    bad[differ] = {"controller": "lqr", "seed": 1, "axis": "sensing", "level": "high",
                   "subject_id": "s02"}[differ]  # fmt: skip
    frame = results_of([good, bad])
    assert frame["failed"].tolist() == [False] * 4 + [True] * 4
    assert "failed" in frame and "failed" in bad  # a copy: the input is not changed
    assert not bad["failed"].any()


def test_prepare_results_names_a_missing_column():
    frame = results_of([run_rows("pid", "none", "s01", [0.1, 0.1, 0.1])])
    for column in ("torque_step_nm", "failed"):
        with pytest.raises(ReportInputError, match=rf"results\.csv: missing column '{column}'"):
            study.prepare_results(frame.drop(columns=[column]))
    text = frame.astype({"failed": str, "diverged": str, "rmse_deg": str})
    text.loc[0, "rmse_deg"] = "–"  # a cell a reader cannot parse: no RMSE
    prepared = study.prepare_results(text)
    assert np.isnan(prepared.loc[0, "rmse_deg"]) and prepared.loc[1, "rmse_deg"] == 0.1
    assert prepared["failed"].dtype == bool and prepared["diverged"].dtype == bool
    assert prepared["rmse_deg"].dtype == float and prepared["torque_step_nm"].dtype == float


# ---------------------------------------------------------------------------- summary


def test_level_summary_on_known_runs():
    rmse = [0.1, 0.2, 0.4, 0.8, 3.0]
    runs = [run_rows("pid", "none", f"s{i}", [r] * 3, step=1.0 + i) for i, r in enumerate(rmse)]
    runs.append(run_rows("pid", "none", "s9", [np.nan] * 3, step=np.nan, diverged=True))
    runs.append(run_rows("lqr", "none", "s1", [0.3] * 3, step=2.0))
    summary = study.level_summary(results_of(runs))
    assert summary.columns.tolist() == list(study.SUMMARY_COLUMNS)
    assert summary["controller"].tolist() == ["pid", "lqr"]  # in the order of the rows
    pid = summary.iloc[0]
    # Percentiles of the finite RMSEs by hand (linear interpolation): 0.2, 0.4, 0.8.
    assert (pid.rmse_q1_deg, pid.rmse_median_deg, pid.rmse_q3_deg) == (
        pytest.approx(0.2, rel=1e-12),
        pytest.approx(0.4, rel=1e-12),
        pytest.approx(0.8, rel=1e-12),
    )
    assert pid.n_runs == 6
    assert pid.failure_rate == pytest.approx(2 / 6, rel=1e-12)  # 3 deg and the diverged run
    assert pid.torque_step_median_nm == pytest.approx(3.0, rel=1e-12)  # NaN left out
    lqr = summary.iloc[1]
    assert (lqr.n_runs, lqr.rmse_median_deg, lqr.failure_rate) == (1, 0.3, 0.0)


def test_level_summary_of_runs_without_an_rmse_is_nan():
    summary = study.level_summary(
        results_of([run_rows("pid", "none", "s1", [np.nan] * 3, step=1.0, diverged=True)])
    )
    row = summary.iloc[0]
    assert math.isnan(row.rmse_median_deg) and math.isnan(row.rmse_q1_deg)
    assert math.isnan(row.rmse_q3_deg) and row.failure_rate == 1.0


def test_failure_magnitude_is_the_smallest_that_failed():
    ladder = dict(disturbed_joint="hip", disturbed_sides="right")
    runs = [
        run_rows("pid", "hip_10", "s1", [0.1] * 3, magnitude_nm=10.0, **ladder),
        run_rows("pid", "hip_30", "s1", [3.0] * 3, magnitude_nm=30.0, **ladder),
        run_rows("pid", "hip_20", "s2", [0.5] * 3, diverged=True, magnitude_nm=20.0, **ladder),
        run_rows("pid", "hip_40", "s1", [0.1] * 3, magnitude_nm=40.0, **ladder),
        run_rows("lqr", "hip_10", "s1", [0.1] * 3, magnitude_nm=10.0, **ladder),
        run_rows("lqr", "hip_40", "s1", [0.1] * 3, magnitude_nm=40.0, **ladder),
        run_rows("pid", "none", "s1", [9.0] * 3, magnitude_nm=0.0, disturbed_joint=None),
        run_rows("pid", "none", "s2", [9.0] * 3, magnitude_nm=0.0, disturbed_joint=""),
    ]
    magnitudes = study.failure_magnitudes(results_of(runs))
    assert magnitudes.to_dict("records")[0] == {
        "controller": "pid",
        "disturbed_joint": "hip",
        "disturbed_sides": "right",
        "failure_magnitude_nm": 20.0,
        "largest_run_nm": 40.0,
    }
    lqr = magnitudes.iloc[1]
    assert math.isnan(lqr.failure_magnitude_nm) and lqr.largest_run_nm == 40.0
    assert len(magnitudes) == 2  # the undisturbed run is not on the ladder
    table = study.failure_table(results_of(runs))
    assert "| pid | 20 |" in table and "| lqr | > 40 |" in table


# ---------------------------------------------------------------------------- the rule


def level(failure_rate, rmse, step):
    return {"failure_rate": failure_rate, "rmse_median_deg": rmse, "torque_step_median_nm": step}


@pytest.mark.parametrize(
    ("proposed", "baseline", "wins"),
    [
        (level(0.2, 9.0, 9.0), level(0.2 + 1e-12, 0.1, 0.1), True),  # fewer failures win
        (level(0.2 + 1e-12, 0.1, 0.1), level(0.2, 9.0, 9.0), False),  # more failures lose
        (level(0.0, 0.5 - 1e-12, 1.0), level(0.0, 0.5, 1.0), True),  # lower RMSE, same step
        (level(0.0, 0.5, 1.0), level(0.0, 0.5, 1.0), False),  # the same RMSE does not win
        (level(0.0, 0.5 + 1e-12, 1.0), level(0.0, 0.5, 1.0), False),
        (level(0.0, 0.4, 1.0 + 1e-12), level(0.0, 0.5, 1.0), False),  # a rougher torque
        (level(0.0, 0.4, 1.0 - 1e-12), level(0.0, 0.5, 1.0), True),
        (level(1.0, 0.1, 0.1), level(1.0, 0.5, 1.0), True),  # all fail: by RMSE and step
    ],
)
def test_beats_at_its_boundaries(proposed, baseline, wins):
    assert study.beats(proposed, baseline) is wins


def _axis(levels):
    """``levels``: per level, ``{controller: (rmse, step)}``; three subjects each."""
    runs = []
    for name, controllers in levels.items():
        for controller, (rmse, step) in controllers.items():
            for s in range(3):
                runs.append(run_rows(controller, name, f"s{s}", [rmse] * 3, step=step))
    return results_of(runs)


WIN = {"proposed": (0.1, 1.0), "smc": (0.2, 1.0), "lqr": (0.3, 1.0)}
LOSE = {"proposed": (0.5, 1.0), "smc": (0.2, 1.0), "lqr": (0.3, 1.0)}


def test_the_thesis_holds_at_exactly_the_level_fraction():
    # Two of four levels won against both: 2 >= 0.5 x 4, the thesis holds.
    results = _axis({"a": WIN, "b": LOSE, "c": WIN, "d": LOSE})
    verdict = study.axis_verdicts(results, RULE).iloc[0]
    assert verdict["holds"] == True  # noqa: E712
    assert (verdict["n_levels"], verdict["wins_smc"], verdict["wins_lqr"]) == (4, 2, 2)
    assert (verdict["compared_smc"], verdict["compared_lqr"]) == (4, 4)
    # One fewer: 1 < 2, it does not.
    results = _axis({"a": WIN, "b": LOSE, "c": LOSE, "d": LOSE})
    assert study.axis_verdicts(results, RULE).iloc[0]["holds"] == False  # noqa: E712
    # At a fraction above one half, two of four are not enough.
    strict = {**RULE, "level_fraction": 0.51}
    results = _axis({"a": WIN, "b": LOSE, "c": WIN, "d": LOSE})
    assert study.axis_verdicts(results, strict).iloc[0]["holds"] == False  # noqa: E712


def test_the_thesis_needs_every_baseline():
    # Beating smc everywhere but lqr nowhere is not the thesis.
    only_smc = {"proposed": (0.25, 1.0), "smc": (0.3, 1.0), "lqr": (0.2, 1.0)}
    verdict = study.axis_verdicts(_axis({"a": only_smc, "b": only_smc}), RULE).iloc[0]
    assert (verdict["wins_smc"], verdict["wins_lqr"], verdict["holds"]) == (2, 0, False)


def test_an_axis_with_a_missing_baseline_is_not_evaluated():
    partial = {"proposed": (0.1, 1.0), "smc": (0.2, 1.0)}
    results = _axis({"a": WIN, "b": partial})
    verdict = study.axis_verdicts(results, RULE).iloc[0]
    assert math.isnan(verdict["holds"])
    assert (verdict["compared_smc"], verdict["compared_lqr"]) == (2, 1)
    assert (verdict["wins_smc"], verdict["wins_lqr"]) == (2, 1)
    # The first baseline missing a level is as incomplete as the last.
    partial = {"proposed": (0.1, 1.0), "lqr": (0.3, 1.0)}
    verdict = study.axis_verdicts(_axis({"a": WIN, "b": partial}), RULE).iloc[0]
    assert math.isnan(verdict["holds"]) and verdict["compared_lqr"] == 2


def test_each_axis_has_its_own_verdict():
    # In the order of the rows, not sorted: sensing first.
    won = _axis({"a": WIN})
    lost = _axis({"a": LOSE})
    won["axis"] = "sensing"
    verdicts = study.axis_verdicts(pd.concat([won, lost], ignore_index=True), RULE)
    assert verdicts["axis"].tolist() == ["sensing", "friction"]
    assert verdicts["holds"].tolist() == [True, False]


def test_randomisation_compares_the_population_scheduler_with_the_nominal_one():
    rule = {**RULE, "randomised": "proposed_population"}
    levels = {"a": {"proposed": (0.3, 1.0), "proposed_population": (0.2, 1.0)}}
    (line,) = study.randomisation_lines(_axis(levels), rule)
    assert "domain randomisation helps" in line and "at 1/1 levels" in line
    levels = {"a": {"proposed": (0.3, 1.0), "proposed_population": (0.3, 1.0)}}
    (line,) = study.randomisation_lines(_axis(levels), rule)
    assert "does not help" in line
    assert study.randomisation_lines(_axis(levels), RULE) == []


# ---------------------------------------------------------------------------- torque step


def test_torque_step_on_a_known_signal():
    # Tick 0 precedes the first command and is left out; then |diff| per joint, both
    # legs pooled: hip steps 1 and 3 Nm on the two legs, knee 0, ankle alternating 2, 4.
    k = np.arange(6, dtype=float)
    torque = np.zeros((6, 2, 3))
    torque[:, 0, 0], torque[:, 1, 0] = k, 3 * k
    torque[:, :, 1] = 7.0
    torque[:, 0, 2] = [100.0, 0, 2, 0, 2, 0]
    torque[:, 1, 2] = [-100.0, 0, -4, 0, -4, 0]
    torque[0] = 1e6  # before the first command: must not count
    np.testing.assert_allclose(torque_step_nm(torque), [2.0, 0.0, 3.0], rtol=1e-12)


def test_torque_step_of_too_short_a_run_is_nan():
    short = torque_step_nm(np.ones((2, 2, 3)))
    assert short.shape == (3,) and np.isnan(short).all()
    assert torque_step_nm(np.ones((3, 2, 3))).tolist() == [0.0, 0.0, 0.0]


def test_results_without_a_ladder_are_all_in_table11():
    # No disturbance columns at all: every run is a level's, none the ladder's.
    results = results_of([run_rows("pid", "none", f"s{i}", [0.1 * (i + 1)] * 3) for i in range(2)])
    assert "disturbed_joint" not in results.columns
    markdown, _ = study.table11(results)
    assert "| friction | none | pid | 2 | 0.15 [0.125, 0.175] | 0.00 | 1 |" in markdown


def test_no_ladder_runs_give_an_empty_table_with_its_columns():
    no_ladder = dict(disturbed_joint=None, disturbed_sides=None, magnitude_nm=0.0)
    results = results_of([run_rows("pid", "none", "s1", [0.1] * 3, **no_ladder)])
    magnitudes = study.failure_magnitudes(results)
    assert magnitudes.empty
    assert list(magnitudes.columns) == [
        "controller",
        "disturbed_joint",
        "disturbed_sides",
        "failure_magnitude_nm",
        "largest_run_nm",
    ]
    assert study.failure_table(results) == "No disturbance-to-failure runs.\n"


def test_an_unparsable_rmse_fails_its_run_and_no_runs_summarise_to_nothing():
    rows = run_rows("pid", "none", "s01", [0.1, 0.1, 0.1]).astype({"rmse_deg": object})
    rows.loc[:2, "rmse_deg"] = "–"  # the joints' RMSEs unreadable: none within the bound
    frame = study.with_failure(rows, BOUND_DEG)
    assert frame["failed"].all()
    empty = study.level_summary(frame.iloc[:0])
    assert empty.empty and list(empty.columns) == list(study.SUMMARY_COLUMNS)
