"""The evaluation stage end to end on a 2 s reference, and the sweep on the joblib launcher."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from sts_repro.stages import evaluate as evaluate_stage

from .conftest import CONF_DIR, ROOT


@pytest.fixture(scope="module")
def reference_artifacts(tmp_path_factory):
    """A reference artifact made by the reference stage into a temporary directory."""
    from sts_repro.stages.reference import run as reference_run

    artifacts = tmp_path_factory.mktemp("artifacts")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="reference", overrides=[f"paths.artifacts_dir={artifacts}"])
    reference_run(cfg)
    return artifacts


def compose_evaluate(artifacts, *overrides, duration_s=2.0):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(
            config_name="evaluate",
            overrides=[
                f"paths.artifacts_dir={artifacts}",
                f"evaluation.duration_s={duration_s}",
                *overrides,
            ],
        )


@pytest.mark.slow
def test_short_evaluation_writes_every_artifact(reference_artifacts):
    cfg = compose_evaluate(
        reference_artifacts, "logging.video.width=160", "logging.video.height=120"
    )
    result = evaluate_stage.run(cfg)
    out = reference_artifacts / "evaluation"
    metrics = pd.read_csv(out / "metrics.csv")
    assert list(metrics.columns) == [
        "controller",
        "rise",
        "seed",
        "joint",
        "rmse_deg",
        "mae_deg",
        "peak_error_deg",
        "rms_torque_nm",
        "peak_torque_nm",
        "diverged",
        "diverged_time_s",
        "cop_outside_s",
    ]
    assert metrics["seed"].isna().all()  # no controller here has trained seeds
    assert (metrics["cop_outside_s"] >= 0).all()  # each run's feet checked
    names = ["pid", "lqr", "smc", "mfac"]
    assert sorted(metrics.controller.unique()) == sorted(names)
    assert set(metrics.joint) == {"hip", "knee", "ankle", "average"}
    assert np.isfinite(metrics[["rmse_deg", "peak_torque_nm"]].to_numpy()).all()
    for name in names:
        series = np.load(out / f"{name}.npz")
        assert series["q"].shape == (2001, 2, 3)
        assert series["torque_nm"].shape == (2001, 2, 3)
    for name in ("table8.md", "table8.tex"):
        assert (out / name).stat().st_size > 0
    for figure in (
        "fig09_hip_tracking",
        "fig10_knee_tracking",
        "fig11_ankle_tracking",
        "fig12_torques",
        "fig13_rmse_radar",
    ):
        for suffix in (".png", ".pdf"):
            assert (out / "figures" / f"{figure}{suffix}").stat().st_size > 0
    from sts_repro.logging.recording import entity_components
    from sts_repro.logging.video import frame_indices

    contents = entity_components(reference_artifacts / "rerun" / "evaluate.rrd")
    n_frames = len(frame_indices(np.arange(2001) * 1e-3, cfg.logging.video.fps))
    for name in names:
        assert (reference_artifacts / "videos" / f"evaluate_{name}.mp4").stat().st_size > 0
        for joint in ("hip", "knee", "ankle"):
            for series in (
                "angle_deg/right",
                "angle_deg/reference",
                "error_deg/left",
                "torque_nm/right",
            ):
                assert contents[f"/evaluate/{name}/{joint}/{series}"]["Scalars:scalars"] == 2001
        for series in (
            "trunk/angle_deg/human",
            "trunk/angle_deg/reference",
            "trunk/torque_nm/human",
        ):
            assert contents[f"/evaluate/{name}/{series}"]["Scalars:scalars"] == 2001
        assert contents[f"/evaluate/{name}/cop_x_m/feet"]["Scalars:scalars"] == 200
        scene = [e for e in contents if e.startswith(f"/evaluate/{name}/scene/")]
        assert any("Transform3D:translation" in contents[e] for e in scene)
        video = contents[f"/evaluate/{name}/video"]
        assert video["AssetVideo:blob"] == 1
        assert video["VideoFrameReference:timestamp"] == n_frames
        assert result["videos"][name].name == f"evaluate_{name}.mp4"
    assert "proposed" in result["skipped"] or "proposed" not in cfg.controllers


def test_one_controller_override_changes_its_gain(reference_artifacts):
    cfg = compose_evaluate(
        reference_artifacts, "controller=pid", "controller.kp.hip=250", "logging.enabled=false"
    )
    assert list(evaluate_stage.selected_controllers(cfg)) == ["pid"]
    assert cfg.controller.kp.hip == 250
    base = evaluate_stage.run(
        compose_evaluate(reference_artifacts, "controller=pid", "logging.enabled=false")
    )
    changed = evaluate_stage.run(cfg)
    rmse = lambda r: r["metrics"].set_index("joint").loc["hip", "rmse_deg"]  # noqa: E731
    assert rmse(base) != rmse(changed)


def test_printed_sign_is_reported_diverged(reference_artifacts):
    """The paper's printed +k1*de1 (the erratum) leaves a 2 deg error bound over the full
    cycle (its peak error is 2.8 deg, the derived law's 0.36, on the default rise with
    the arm swing): reported diverged."""
    cfg = compose_evaluate(
        reference_artifacts,
        "controller=mfac",
        "controller.printed_sign=true",
        "evaluation.error_bound_deg=2",
        "logging.enabled=false",
        duration_s="null",
    )
    metrics = evaluate_stage.run(cfg)["metrics"]
    assert metrics["diverged"].all()
    assert metrics["diverged_time_s"].notna().all()
    assert np.isfinite(metrics["rmse_deg"]).all()  # computed over the time it ran


def test_missing_reference_is_named(tmp_path):
    cfg = compose_evaluate(tmp_path, "logging.enabled=false")
    with pytest.raises(
        evaluate_stage.EvaluationError, match="reference.npz: reference artifact not found"
    ):
        evaluate_stage.run(cfg)
    assert not (tmp_path / "evaluation").exists()


def test_a_duration_beyond_the_reference_is_named(reference_artifacts):
    cfg = compose_evaluate(reference_artifacts, "logging.enabled=false", duration_s=11)
    with pytest.raises(
        evaluate_stage.EvaluationError,
        match=r"^evaluation\.duration_s=11 must lie in \(0, 10\.0\] s$",
    ):
        evaluate_stage.run(cfg)


def test_unknown_controller_fails_clearly(reference_artifacts):
    command = [
        sys.executable,
        "-m",
        "pipelines.evaluate",
        "controller=nosuch",
        f"paths.artifacts_dir={reference_artifacts}",
    ]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    assert "nosuch" in done.stderr
