"""A controller class in a temporary module outside the package runs through evaluate,
the sweep (two magnitudes), the uncertainty study (one axis, level and subject) and the
report, and appears in each artifact and in the ranking."""

from __future__ import annotations

import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from .conftest import CONF_DIR

USER_MODULE = """
class SoftPD:
    '''A user's joint PD (Nm/rad, Nm s/rad) that also takes the nominal model.'''

    def __init__(self, name, kp, kd, model):
        self.name, self.kp, self.kd, self.model = name, kp, kd, model

    def reset(self):
        pass

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref):
        return self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
"""

ADD = "+controllers.byo={_target_: byo_ctrl.SoftPD, name: byo, kp: 3000.0, kd: 100.0}"
SHORT = "evaluation.duration_s=0.5"


@pytest.mark.slow
def test_a_user_controller_runs_through_every_stage(tmp_path, monkeypatch):
    from sts_repro.logging.recording import entity_components
    from sts_repro.stages import evaluate, report, sweep, uncertainty
    from sts_repro.stages.reference import run as reference_run

    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "byo_ctrl.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path / "user"))
    artifacts = tmp_path / "artifacts"
    paths = f"paths.artifacts_dir={artifacts}"
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        reference_run(compose(config_name="reference", overrides=[paths]))
        evaluated = evaluate.run(
            compose(
                config_name="evaluate",
                overrides=[paths, ADD, SHORT, "evaluation.only=[pid,byo]"]
                + ["logging.video.width=160", "logging.video.height=120"],
            )
        )
        job = [paths, ADD, SHORT, "sweep.controller=byo", "disturbance.joint=knee"]
        job += ["sweep.magnitudes_nm=[0,12]", "disturbance.start_s=0.1"]
        job += ["disturbance.duration_s=0.2"]
        sweep_cfg = compose(config_name="sweep", overrides=[*job, "logging.enabled=false"])
        sweep.run(sweep_cfg)
        swept = sweep.aggregate(sweep_cfg)
        study = [paths, ADD, SHORT, "uncertainty.axis=friction", "uncertainty.controller=byo"]
        study += [
            "uncertainty.axes.friction.levels=[{name: geared, overrides: ['friction=geared']}]",
            "uncertainty.axes.friction.subjects=1",
            "logging.enabled=false",
        ]
        study_cfg = compose(config_name="uncertainty", overrides=study)
        assert uncertainty.run(study_cfg, study)["run"] == 1
        uncertainty.aggregate(study_cfg)
        reported = report.run(compose(config_name="report", overrides=[paths]))

    out = artifacts / "evaluation"
    assert set(evaluated["metrics"]["controller"]) == {"pid", "byo"}
    assert "| byo | Hip |" in (out / "table8.md").read_text()
    assert (out / "byo.npz").exists() and (out / "figures" / "fig09_hip_tracking.png").exists()
    assert (artifacts / "videos" / "evaluate_byo.mp4").stat().st_size > 0
    assert any(
        e.startswith("/evaluate/byo/")
        for e in entity_components(artifacts / "rerun" / "evaluate.rrd")
    )
    robustness = swept["robustness"]
    assert set(robustness["magnitude_nm"]) == {0, 12} and set(robustness["controller"]) == {"byo"}
    assert "byo ours" in (artifacts / "sweep" / "table10.md").read_text()
    results = pd.read_csv(artifacts / "uncertainty" / "results.csv")
    assert set(results["controller"]) == {"byo"} and set(results["axis"]) == {"friction"}
    assert "| friction | geared | byo |" in (artifacts / "uncertainty" / "table11.md").read_text()
    table = pd.read_csv(artifacts / "report" / "ranking.csv")
    assert set(table["controller"]) == {"pid", "byo"}
    byo = table.set_index("controller").loc["byo"]
    assert byo["friction_failure_rate"] == results.loc[0, "failed"] * 1.0
    assert pd.isna(byo["first_failure_nm"])  # the sweep's 12 Nm does not make it diverge
    text = reported["report"].read_text()
    assert "## Ranking of every controller" in text
    assert any(line.startswith("| ") and " | byo | " in line for line in text.splitlines())
