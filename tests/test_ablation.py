"""The ablation ladder: every rung builds and runs, the constant schedules are the gains in
force, the estimator-free rung has no estimate, the active network covers the reference,
the tune stage writes what rbf_mfac_tuned reads, and the ladder's own table beside an
unchanged Table 8."""

import json

import numpy as np
import pandas as pd
import pytest

from pipelines._stage import run_stage
from sts_repro.controllers import ControllerConfigError, build_controller
from sts_repro.evaluation.rollout import simulate
from sts_repro.report import paper
from sts_repro.runs.controller import build_for_reference, run_controller
from sts_repro.runs.subject import load_stage_reference
from sts_repro.stages import evaluate as evaluate_stage
from sts_repro.stages import tune as tune_stage
from sts_repro.task import SitToStandPhysics

from .conftest import compose_config

LADDER = (
    "mfac",
    "rbf_mfac",
    "rbf_mfac_max",
    "rbf_mfac_tuned",
    "rbf_mfac_no_estimator",
    "rbf_mfac_active",
    "proposed",
)


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory):
    """An artifacts directory with the default reference (the reference stage's)."""
    from sts_repro.stages.reference import run as reference_run

    root = tmp_path_factory.mktemp("artifacts")
    reference_run(compose_config("reference", f"paths.artifacts_dir={root}"))
    return root


def evaluate_cfg(artifacts, *overrides, duration_s=1.0):
    return compose_config(
        "evaluate",
        f"paths.artifacts_dir={artifacts}",
        f"evaluation.duration_s={'null' if duration_s is None else duration_s}",
        "logging.enabled=false",
        *overrides,
    )


def write_scales(artifacts, value):
    path = artifacts / "tuning" / "best_scales.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    gains = {g: {j: value for j in ("hip", "knee", "ankle")} for g in ("k1", "k2", "k_r")}
    path.write_text(json.dumps({"scales": gains}))
    return path


def test_the_ladder_is_the_configured_set():
    assert tuple(compose_config("evaluate").ablation) == LADDER
    assert tuple(compose_config("evaluate", "controllers=ablation").controllers) == LADDER


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in LADDER if n != "proposed"])
def test_each_rung_builds_and_runs_a_short_rollout(artifacts, name):
    write_scales(artifacts, 1.2)
    cfg = evaluate_cfg(artifacts)
    reference = load_stage_reference(cfg)
    (run,) = run_controller(cfg, cfg.ablation[name], reference)
    assert run.controller == name and not run.diverged
    assert len(run.t) == len(reference)
    assert np.rad2deg(np.abs(run.error)).max() < 1.0  # tracks within a degree
    assert run.estimate is not None and run.estimate.f_hat.shape == (len(reference), 2, 3)


@pytest.mark.slow
def test_constant_schedules_are_the_gains_in_force(artifacts):
    cfg = evaluate_cfg(artifacts, duration_s=0.5)
    reference = load_stage_reference(cfg)
    physics = SitToStandPhysics.from_config(cfg.plant, reference.seated_posture_deg())
    nominal = build_controller(cfg.ablation.rbf_mfac, physics)
    top = build_controller(cfg.ablation.rbf_mfac_max, physics)
    for gains in ("k1", "k2", "k_r"):
        np.testing.assert_allclose(getattr(top, gains), 1.5 * getattr(nominal, gains))
    # Through a whole run (the closed loop steps an idle action every agent step): still 1.5.
    run = simulate(physics, top, reference)
    np.testing.assert_allclose(top.gain_scale, 1.5)
    np.testing.assert_allclose(top.k2, 1.5 * nominal.k2_nominal)
    # and the control: the nominal rung keeps 1 through its run.
    simulate(physics, nominal, reference)
    np.testing.assert_allclose(nominal.gain_scale, 1.0)
    assert not run.diverged


@pytest.mark.slow
def test_no_estimator_keeps_f_hat_identically_zero(artifacts):
    cfg = evaluate_cfg(artifacts, duration_s=4.0)
    reference = load_stage_reference(cfg)
    (without,) = run_controller(cfg, cfg.ablation.rbf_mfac_no_estimator, reference)
    (with_rbf,) = run_controller(cfg, cfg.ablation.rbf_mfac, reference)
    assert np.all(without.estimate.f_hat == 0.0)
    assert np.abs(with_rbf.estimate.f_hat).max() > 1.0  # control: the estimator does learn


def test_active_centres_lie_on_the_reference_and_overlap(artifacts, plant_cfg):
    cfg = evaluate_cfg(artifacts, duration_s=None)
    reference = load_stage_reference(cfg)
    physics = SitToStandPhysics.from_config(cfg.plant, reference.seated_posture_deg())
    active = build_for_reference(cfg.ablation.rbf_mfac_active, physics, reference)
    path = np.stack([reference.q, reference.qd, reference.q, reference.qd], axis=-1)  # (N, 3, 4)
    for j in range(3):
        centres = active._centres_rad[j]
        gaps = np.linalg.norm(path[:, j, None, :] - centres[None], axis=-1).min(axis=0)
        np.testing.assert_allclose(gaps, 0.0, atol=1e-12)  # every centre is a reference sample
        np.testing.assert_allclose(centres[0], path[0, j])  # seated
        np.testing.assert_allclose(centres[-1], path[-1, j])  # final standing
    h = active.activation(path)
    assert (np.sum(h**2, axis=-1) > 0.5).all()  # the network answers along the whole rise
    # Neighbouring neurons overlap: midway between two, each answers exp(-1/8) or more.
    for j in range(3):
        for r in range(4):
            mid = 0.5 * (active._centres_rad[j, r] + active._centres_rad[j, r + 1])
            x = np.tile(mid, (3, 1))
            assert active.activation(x)[j, [r, r + 1]].min() > 0.5
    # Control: the rest-centred default network is silent somewhere along the same path.
    rest = build_controller(cfg.ablation.rbf_mfac, physics)
    assert (np.sum(rest.activation(path) ** 2, axis=-1) < 0.1).any()


def test_an_active_network_without_its_reference_is_refused(artifacts):
    cfg = evaluate_cfg(artifacts)
    physics = SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated)
    controller = build_controller(cfg.ablation.rbf_mfac_active, physics)
    with pytest.raises(ControllerConfigError, match="along_reference"):
        controller.reset()


@pytest.mark.slow
def test_tune_on_a_tiny_budget_writes_what_rbf_mfac_tuned_reads(tmp_path, artifacts):
    out = tmp_path / "tuning"
    cfg = compose_config(
        "tune",
        f"paths.artifacts_dir={artifacts}",
        f"tune.out_dir={out}",
        "tune.trials=3",
        "tune.start_scales=[1.5]",
        "env.duration_s=0.3",
    )
    result = tune_stage.run(cfg)
    best = json.loads((out / "best_scales.json").read_text())
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == 3 and (trials["state"] == "COMPLETE").all()
    assert trials.loc[0, "k1_hip"] == 1.5  # the enqueued start
    assert best["return"] == pytest.approx(trials["return"].max())
    values = [v for gain in best["scales"].values() for v in gain.values()]
    assert len(values) == 9 and all(0.5 <= v <= 1.5 for v in values)
    assert result["best"]["scales"] == best["scales"]
    # The return is the env's: the best trial's scales give it again.
    env = tune_stage.make_gain_env(cfg)
    scale = np.array(
        [[best["scales"][g][j] for g in ("k1", "k2", "k_r")] for j in ("hip", "knee", "ankle")]
    )
    again, unsafe = tune_stage.episode_return(env, scale)
    assert again == pytest.approx(best["return"], rel=1e-9) and not unsafe
    tuned = compose_config(
        "evaluate", "controller=rbf_mfac_tuned", f"controller.gain_scale={out}/best_scales.json"
    ).controller
    physics = SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated)
    controller = build_controller(tuned, physics)
    np.testing.assert_allclose(controller.constant_gain_scale, scale)


def test_tune_refuses_a_bad_budget(artifacts):
    cfg = compose_config("tune", f"paths.artifacts_dir={artifacts}", "tune.trials=0")
    with pytest.raises(tune_stage.TuneConfigError, match="tune.trials=0"):
        tune_stage.run(cfg)


def test_a_missing_tuned_file_is_one_line_naming_it(tmp_path, artifacts, capsys):
    cfg = evaluate_cfg(
        artifacts,
        "controller=rbf_mfac_tuned",
        f"controller.gain_scale={tmp_path}/nosuch/best_scales.json",
    )
    with pytest.raises(SystemExit) as exit_info:
        run_stage("evaluate", evaluate_stage.run, cfg, str(tmp_path / "out"))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "nosuch/best_scales.json" in err and "make tune" in err
    assert not (tmp_path / "out").exists()


def test_bad_constant_scales_are_named(artifacts):
    cfg = evaluate_cfg(artifacts, "controller=rbf_mfac_max", "controller.gain_scale.k1.hip=1.7")
    physics = SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated)
    with pytest.raises(ControllerConfigError, match="controller.gain_scale"):
        build_controller(cfg.controller, physics)


@pytest.mark.slow
def test_the_evaluate_stage_writes_the_ladder_beside_an_unchanged_table8(artifacts):
    write_scales(artifacts, 1.5)
    cfg = evaluate_cfg(artifacts, duration_s=1.0)
    result = evaluate_stage.run(cfg)
    out = artifacts / "evaluation"
    metrics = pd.read_csv(out / "metrics.csv")
    assert set(metrics["controller"]) <= set(paper.CONTROLLERS)  # the paper's five only
    table8 = (out / "table8.md").read_text()
    assert "rbf_mfac" not in table8
    ablation = pd.read_csv(out / "ablation.csv")
    ran = [n for n in LADDER if n != "proposed"]  # no trained policy here
    assert list(dict.fromkeys(ablation["controller"])) == ran
    markdown = (out / "ablation.md").read_text()
    for name in ran:
        assert f"| {name} |" in markdown
    assert "\\begin{tabular}" in (out / "ablation.tex").read_text()
    assert "proposed" in result["skipped"]
    # The rung named like one of the paper's set is that run: the same numbers.
    rows = metrics[(metrics["controller"] == "mfac")].set_index("joint")["rmse_deg"]
    ladder = ablation[(ablation["controller"] == "mfac")].set_index("joint")["rmse_deg"]
    pd.testing.assert_series_equal(rows, ladder)
    # The tuned file at 1.5 everywhere makes rung 4 rung 3.
    tuned = ablation[ablation["controller"] == "rbf_mfac_tuned"]["rmse_deg"].to_numpy()
    top = ablation[ablation["controller"] == "rbf_mfac_max"]["rmse_deg"].to_numpy()
    np.testing.assert_array_equal(tuned, top)
    for suffix in (".png", ".pdf"):
        assert (out / "figures" / f"fig_estimator{suffix}").stat().st_size > 0
    lines = (out / "estimator.md").read_text()
    # 1 s ends before seat-off: every RBF controller's line says there is nothing to measure.
    assert "- rbf_mfac_active: no tick after seat-off, nothing to measure." in lines
    assert "nan" not in lines
    assert "pid" not in lines  # controllers without an RBF have no estimator line


def test_a_subset_or_one_controller_runs_no_ladder(artifacts):
    assert evaluate_stage.ablation_controllers(evaluate_cfg(artifacts, "controller=pid")) == {}
    only = evaluate_cfg(artifacts, "evaluation.only=[pid]")
    assert evaluate_stage.ablation_controllers(only) == {}
    assert list(evaluate_stage.ablation_controllers(evaluate_cfg(artifacts))) == list(LADDER)
