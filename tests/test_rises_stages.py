"""The reference and evaluation stages on every rise of a five-times-sit-to-stand file:
the rise list, one reference per rise, the refusals, the recording's Table 8."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sts_repro.reference.io import ReferenceDataError, load_reference, load_reference_meta

from .conftest import ROOT, compose_config
from .test_reference_rises import write_five_rises

# A short reference (1 s at the physics rate) keeps the stage's plant checks quick.
SHORT = ("reference=opensim", "reference.duration_s=1.0", "logging.enabled=false")


def reference_cfg(artifacts, path, *overrides):
    return compose_config(
        "reference",
        *SHORT,
        f"paths.artifacts_dir={artifacts}",
        f"reference.opensim.path={path}",
        *overrides,
    )


def run_reference(artifacts, path, *overrides):
    from sts_repro.stages.reference import run

    return run(reference_cfg(artifacts, path, *overrides))


@pytest.fixture(scope="module")
def every_rise(tmp_path_factory):
    """``rise=all`` on the five-rise file: the stage's result and the artifacts."""
    artifacts = tmp_path_factory.mktemp("artifacts")
    path, expected = write_five_rises(artifacts / "five.mot")
    artifacts_dir = artifacts / "out"
    # A single reference of an earlier run, which rise=all must not leave behind.
    (artifacts_dir / "reference").mkdir(parents=True)
    (artifacts_dir / "reference" / "reference.npz").write_bytes(b"stale")
    result = run_reference(artifacts_dir, path, "reference.opensim.rise=all")
    return result, artifacts_dir, expected


@pytest.mark.slow
def test_rise_all_lists_five_rises_and_writes_one_reference_each(every_rise):
    result, artifacts, expected = every_rise
    listed = pd.read_csv(artifacts / "reference" / "rises.csv")
    assert listed["rise"].tolist() == ["1", "2", "3", "4", "5"] or listed["rise"].tolist() == [
        1,
        2,
        3,
        4,
        5,
    ]
    np.testing.assert_allclose(listed["start_s"], [s for s, _ in expected], atol=0.08)
    assert (listed["seated_knee_deg"] > 60).all()
    assert set(listed["status"]) == {"chosen"}
    manifest = json.loads((artifacts / "reference" / "rises" / "rises.json").read_text())
    assert sorted(manifest["references"]) == ["1", "2", "3", "4", "5"]
    assert not (artifacts / "reference" / "reference.npz").exists()
    for k, (start, _) in enumerate(expected, start=1):
        npz = artifacts / "reference" / "rises" / f"rise_{k}" / "reference.npz"
        meta = load_reference_meta(npz)
        assert meta["opensim"]["rise"] == k
        assert meta["window_s"][0] == pytest.approx(start, abs=0.08)
        ref = load_reference(npz)
        assert np.rad2deg(ref.q[0, 1]) > 60  # every reference starts seated
    # The balance columns are the static check's, rise by rise.
    for k, row in listed.iterrows():
        meta = load_reference_meta(
            artifacts / "reference" / "rises" / f"rise_{k + 1}" / "reference.npz"
        )
        cop = meta["static_check"]["cop_outside_s"]
        assert row["cop_outside_s"] == pytest.approx(cop)
        assert row["balanceable"] == (cop == 0.0)


@pytest.mark.slow
def test_rise_all_evaluates_every_controller_on_each_rise(every_rise):
    from sts_repro.stages.evaluate import run

    _, artifacts, _ = every_rise
    cfg = compose_config(
        "evaluate",
        f"paths.artifacts_dir={artifacts}",
        "evaluation.duration_s=0.1",
        "evaluation.only=[pid,lqr]",
        "logging.enabled=false",
    )
    result = run(cfg)
    metrics = pd.read_csv(artifacts / "evaluation" / "metrics.csv")
    assert "rise" in metrics.columns
    assert sorted(metrics["rise"].unique()) == [1, 2, 3, 4, 5]
    assert set(metrics["controller"]) == {"pid", "lqr"}
    per_rise = pd.read_csv(artifacts / "evaluation" / "table8_rises.csv")
    assert len(per_rise) == 5 * 2 * 4  # rises x controllers x (three joints + average)
    summary = pd.read_csv(artifacts / "evaluation" / "table8_over_rises.csv")
    pid = per_rise[(per_rise["controller"] == "pid") & (per_rise["joint"] == "average")]
    row = summary[(summary["controller"] == "pid") & (summary["joint"] == "average")].iloc[0]
    values = pid["rmse_deg"].to_numpy()
    low, high = stats.t.interval(0.95, len(values) - 1, loc=values.mean(), scale=stats.sem(values))
    assert row["rmse_deg_mean"] == pytest.approx(values.mean())
    assert row["rmse_deg_ci95_half"] == pytest.approx(0.5 * (high - low))
    assert "over the 5 rises" in (artifacts / "evaluation" / "table8.md").read_text()
    for k in range(1, 6):
        assert (artifacts / "evaluation" / f"rise_{k}" / "pid.npz").exists()
    assert set(result["rollouts"]) == {1, 2, 3, 4, 5}


@pytest.mark.slow
def test_a_window_that_starts_standing_is_refused_and_nothing_is_written(tmp_path):
    path, expected = write_five_rises(tmp_path / "five.mot")
    standing_s = expected[0][1] + 0.3
    artifacts = tmp_path / "out"
    command = [
        sys.executable, "-m", "pipelines.reference", *SHORT,
        f"paths.artifacts_dir={artifacts}", f"reference.opensim.path={path}",
        f"reference.opensim.window.start_s={standing_s}",
        f"reference.opensim.window.end_s={expected[1][1]}",
    ]  # fmt: skip
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: reference: {path}: the window ")
    assert lines[0].count("reference:") == 1  # the stage's prefix once
    assert f"starts at {standing_s:g} s, not seated (hip 0.0, knee 0.0" in lines[0]
    assert not (artifacts / "reference").exists() or not any(
        p.suffix in (".npz", ".csv", ".png", ".json") and p.name != "timing.json"
        for p in (artifacts / "reference").rglob("*")
    )


@pytest.mark.slow
def test_a_rise_the_seat_contradicts_is_refused_alone_and_skipped_under_all(tmp_path):
    path, _ = write_five_rises(tmp_path / "planted.mot", planted=3)
    artifacts = tmp_path / "out"
    with pytest.raises(ReferenceDataError, match=r"rise 3 .*: the reference's seat carries"):
        run_reference(artifacts, path, "reference.opensim.rise=3")
    assert not (artifacts / "reference").exists()
    result = run_reference(artifacts, path, "reference.opensim.rise=all")
    listed = {row["rise"]: row for row in result["rises"]}
    assert listed[3]["status"].startswith("cannot be used: the reference's seat carries")
    assert sorted(result["references"]) == [1, 2, 4, 5]
    manifest = json.loads((artifacts / "reference" / "rises" / "rises.json").read_text())
    assert sorted(manifest["references"]) == ["1", "2", "4", "5"]
    assert "hips" in manifest["skipped"]["3"]
    assert not (artifacts / "reference" / "rises" / "rise_3").exists()
