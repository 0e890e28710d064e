"""A tiny disturbance sweep on the joblib launcher writes robustness.csv with the expected rows."""

import subprocess
import sys

import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from .conftest import CONF_DIR, ROOT


def sweep_configs(tmp_path, *override_lists):
    """The reference artifact in ``tmp_path``, and a sweep config per list of overrides."""
    from sts_repro.stages.reference import run as reference_run

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        reference_run(
            compose(config_name="reference", overrides=[f"paths.artifacts_dir={tmp_path}"])
        )
        return [compose(config_name="sweep", overrides=list(o)) for o in override_lists]


@pytest.mark.slow
def test_tiny_sweep_on_joblib(tmp_path):
    sweep_configs(tmp_path)  # the reference artifact only
    command = [
        sys.executable,
        "-m",
        "pipelines.sweep",
        "--multirun",
        f"paths.artifacts_dir={tmp_path}",
        "sweep.controller=pid",
        "disturbance.joint=knee",
        "sweep.magnitudes_nm=[0,12]",
        "disturbance.start_s=0.5",
        "disturbance.duration_s=0.5",
        "evaluation.duration_s=1.5",
    ]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "joblib" in (tmp_path / "sweep" / "jobs" / "multirun.yaml").read_text()
    frame = pd.read_csv(tmp_path / "sweep" / "robustness.csv")
    assert list(frame.columns[:3]) == ["controller", "seed", "disturbed_joint"]
    assert len(frame) == 2 * 3  # two magnitudes x three tracked joints
    assert set(frame.magnitude_nm) == {0, 12}
    assert set(frame.joint) == {"hip", "knee", "ankle"}
    knee = frame[frame.joint == "knee"].set_index("magnitude_nm")["rmse_deg"]
    # The disturbance shows in the disturbed joint's tracking (measured: RMSE 0.0250 deg
    # at 0 Nm, 0.0302 deg at 12 Nm, 21 % more).
    assert knee[12] > 1.08 * knee[0]
    assert (tmp_path / "sweep" / "table10.md").stat().st_size > 0
    assert (tmp_path / "sweep" / "robustness.png").stat().st_size > 0
    from sts_repro.logging.recording import entity_components

    entities = entity_components(tmp_path / "rerun" / "sweep.rrd")
    assert "/sweep/knee/pid/12Nm/error_deg/knee" in entities
    assert "/sweep/knee/pid/0Nm/torque_nm/knee" in entities


def test_sweep_refuses_a_window_outside_the_episode(tmp_path):
    from sts_repro.stages import sweep

    overrides = [f"paths.artifacts_dir={tmp_path}", "sweep.controller=pid"]
    overrides += ["disturbance.joint=hip", "evaluation.duration_s=2.0"]
    (cfg,) = sweep_configs(tmp_path, overrides)
    with pytest.raises(ValueError, match="outside the 2.0 s episode"):
        sweep.run(cfg)
    assert not (tmp_path / "sweep").exists()


def test_a_gain_override_of_controllers_reaches_the_sweep_cell(tmp_path):
    # The sweep's controllers are the evaluation's: controllers.pid.kp.hip changes the cell.
    from sts_repro.stages import sweep

    base = [
        f"paths.artifacts_dir={tmp_path}",
        "sweep.controller=pid",
        "disturbance.joint=hip",
        "sweep.magnitudes_nm=[12]",
        "disturbance.start_s=0.2",
        "disturbance.duration_s=0.3",
        "evaluation.duration_s=0.6",
    ]
    default, stiff = sweep_configs(tmp_path, base, [*base, "controllers.pid.kp.hip=2000"])
    hip = [
        next(r["peak_error_deg"] for r in sweep.run(cfg)["rows"] if r["joint"] == "hip")
        for cfg in (default, stiff)
    ]
    assert hip[1] < 0.26 * hip[0]  # measured: 0.0094 against 0.0567 deg (0.165 times)


def test_a_job_runs_every_magnitude_on_one_compiled_plant(tmp_path, monkeypatch):
    """One job is a controller and a disturbed joint: its magnitudes share one plant (the
    disturbance is an applied torque), and each still gets its own cell."""
    from sts_repro.stages import sweep
    from sts_repro.task import SitToStandPhysics

    overrides = [
        f"paths.artifacts_dir={tmp_path}",
        "sweep.controller=pid",
        "disturbance.joint=ankle",
        "sweep.magnitudes_nm=[0,6,12]",
        "disturbance.start_s=0.2",
        "disturbance.duration_s=0.2",
        "evaluation.duration_s=0.5",
        "logging.enabled=false",
    ]
    cfg, empty = sweep_configs(tmp_path, overrides, [*overrides, "sweep.magnitudes_nm=[]"])
    built = []
    original = SitToStandPhysics.from_config.__func__
    monkeypatch.setattr(
        SitToStandPhysics,
        "from_config",
        classmethod(lambda cls, *a, **k: built.append(1) or original(cls, *a, **k)),
    )
    rows = sweep.run(cfg)["rows"]
    assert len(built) == 1
    assert sorted({r["magnitude_nm"] for r in rows}) == [0.0, 6.0, 12.0]
    assert cfg.disturbance.magnitude_nm == 0.0  # the job's config is left as composed
    cells = sorted(p.name for p in (tmp_path / "sweep" / "cells").glob("*.csv"))
    assert cells == ["pid__ankle__0.csv", "pid__ankle__12.csv", "pid__ankle__6.csv"]
    ankle = {r["magnitude_nm"]: r["rmse_deg"] for r in rows if r["joint"] == "ankle"}
    assert ankle[12.0] > ankle[6.0] > ankle[0.0]
    with pytest.raises(ValueError, match="sweep.magnitudes_nm: no magnitudes"):
        sweep.run(empty)
