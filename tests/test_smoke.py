"""`make smoke` (pipelines/smoke.py): its overrides reach every stage of `make reproduce`
at the tiny budget, and every stage and seed gets its own recording. The end-to-end smoke
run itself is in .ci/run, not in `make test`."""

from pathlib import Path

import pytest

from pipelines import reproduce, smoke


@pytest.fixture(scope="module")
def smoke_configs():
    return smoke.stage_configs(list(smoke.SMOKE_OVERRIDES))


@pytest.fixture(scope="module")
def paper_configs():
    return smoke.stage_configs([])


def test_every_smoke_override_reaches_a_stage():
    for override in smoke.SMOKE_OVERRIDES:
        reached = [
            s.name
            for s in reproduce.STAGES
            if override in reproduce.overrides_for(s.config, [override])
        ]
        assert reached, f"{override} reaches no stage"


def test_every_stage_runs_at_the_smoke_budget(smoke_configs):
    assert set(smoke_configs) == {s.name for s in reproduce.STAGES}
    for name, cfg in smoke_configs.items():
        assert cfg.paths.artifacts_dir == "artifacts/smoke", name
    for name in ("train", "train_population", "tune"):
        cfg = smoke_configs[name]
        assert cfg.train.episodes == 2 and cfg.env.duration_s == 1, name
        assert cfg.td3.batch_size == cfg.td3.learning_starts == 32, name
        assert list(cfg.train.torch_threads) == [1], name
    for name in smoke.TRAINING_STAGES:
        assert list(smoke_configs[name].train.seeds) == [0], name
    assert smoke_configs["tune"].tune.trials == 2
    assert smoke_configs["train_population"].train.population.size == 2
    for name in ("evaluate", "sweep", "uncertainty"):
        cfg = smoke_configs[name]
        assert cfg.evaluation.duration_s == 1, name
        assert list(cfg.controllers.proposed.scheduler.seeds) == [0], name
        assert cfg.disturbance.start_s + cfg.disturbance.duration_s <= 1, name
    sweep = smoke_configs["sweep"]
    assert (sweep.sweep.joints, list(sweep.sweep.magnitudes_nm)) == ("hip,knee", [0, 12])
    study = smoke_configs["uncertainty"].uncertainty
    assert all(len(axis.levels) == 1 for axis in study.axes.values())
    assert set(study.axes) == {
        "population",
        "friction",
        "sensing",
        "actuation",
        "human",
        "disturbance",
    }
    assert smoke_configs["report"].report.smoke is True


def test_the_paper_run_is_not_a_smoke_run(paper_configs):
    configs = paper_configs
    assert configs["report"].report.smoke is False
    assert configs["train"].train.episodes == 100
    assert len(configs["uncertainty"].uncertainty.axes.disturbance.levels) > 1


@pytest.mark.parametrize("run_kind", ["paper", "smoke"])
def test_one_recording_per_stage_and_seed(run_kind, request):
    configs = request.getfixturevalue(f"{run_kind}_configs")
    expected = smoke.expected_recordings(configs)
    paths = [p for stage_paths in expected.values() for p in stage_paths]
    assert len(paths) == len(set(paths))  # no stage overwrites another's
    for stage in smoke.TRAINING_STAGES:
        assert len(expected[stage]) == len(configs[stage].train.seeds) >= 1
    assert {p.parent for p in paths} == {Path(str(configs["evaluate"].paths.rerun_dir))}
    assert set(expected) == {
        "reference",
        "evaluate",
        "sweep",
        "uncertainty",
        *smoke.TRAINING_STAGES,
    }
