"""The uncertainty study: the population, the study's config errors, skip/resume of cells,
the aggregate, Table 11 and the verdict rule (planted data both ways)."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from sts_repro.logging.recording import entity_components
from sts_repro.model.population import (
    PERTURBED_SEGMENTS,
    PopulationConfigError,
    perturb_segments,
    sample_population,
)
from sts_repro.report import uncertainty as study_report
from sts_repro.stages import uncertainty

from .conftest import CONF_DIR, POPULATION, ROOT, compose_config


def test_population_is_reproducible_from_its_seed():
    first, again = sample_population(POPULATION), sample_population(POPULATION)
    other = sample_population({**POPULATION, "seed": 8})
    assert [(s.height_m, s.body_mass_kg) for s in first] == [
        (s.height_m, s.body_mass_kg) for s in again
    ]
    assert [s.height_m for s in first] != [s.height_m for s in other]
    assert [s.subject_id for s in first[:3]] == ["s01", "s02", "s03"]
    assert first[:5] == sample_population({**POPULATION, "size": 5})


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"size": 0}, "uncertainty.population.size"),
        ({"log_height_sd": 0.0}, "uncertainty.population.log_height_sd"),
        ({"log_correlation": 1.0}, "uncertainty.population.log_correlation"),
    ],
)
def test_bad_population_names_its_key(change, key):
    with pytest.raises(PopulationConfigError, match=key.replace(".", r"\.")):
        sample_population({**POPULATION, **change})


def test_population_has_the_configured_distribution():
    subjects = sample_population({**POPULATION, "size": 4000})
    log_h = np.log([s.height_m for s in subjects])
    log_m = np.log([s.body_mass_kg for s in subjects])
    assert abs(log_h.mean() - 0.516) < 0.005 and abs(log_h.std() - 0.059) < 0.004
    assert abs(log_m.mean() - 4.396) < 0.02 and abs(log_m.std() - 0.262) < 0.015
    assert abs(np.corrcoef(log_h, log_m)[0, 1] - 0.46) < 0.05


def test_perturbed_subject_keeps_its_mass_and_builds():
    from sts_repro.task import SitToStandPhysics

    (subject,) = perturb_segments(sample_population({**POPULATION, "size": 1}), 0.2, 1)
    assert set(subject.mass_scale) == set(PERTURBED_SEGMENTS)
    assert all(
        0.8 <= v <= 1.2 for v in [*subject.mass_scale.values(), *subject.inertia_scale.values()]
    )
    base = compose_config("uncertainty").plant
    cfg = compose_config("uncertainty", *subject.plant_overrides(base))
    seg = cfg.plant.segments
    body = seg.hat.mass_fraction + 2 * (
        seg.thigh.mass_fraction + seg.shank.mass_fraction + seg.foot.mass_fraction
    )
    assert body == pytest.approx(1.0, abs=1e-5)
    assert seg.thigh.mass_fraction != base.segments.thigh.mass_fraction
    assert cfg.plant.subject.height_m == pytest.approx(subject.height_m, rel=1e-5)
    physics = SitToStandPhysics.from_config(cfg.plant, cfg.plant.postures_deg.seated)
    assert physics.model.ptr.nbody > 0


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["uncertainty.population.size=0"], "uncertainty.population.size"),
        (["uncertainty.population.size=-3"], "uncertainty.population.size"),
        (["uncertainty.axes.population.subjects=31"], "uncertainty.axes.population.subjects"),
        (["uncertainty.axis=nosuch"], "uncertainty.axis='nosuch'"),
        (["uncertainty.controller=nosuch"], "uncertainty.controller='nosuch'"),
        (["uncertainty.axes.population.levels=[]"], "uncertainty.axes.population.levels"),
    ],
)
def test_bad_study_config_is_one_error_naming_the_key(tmp_path, overrides, message):
    base = ["uncertainty.axis=population", "uncertainty.controller=pid"]
    cfg = compose_config("uncertainty", f"paths.artifacts_dir={tmp_path}", *base, *overrides)
    with pytest.raises(ValueError, match=message.replace(".", r"\.").replace("'", "'")) as error:
        uncertainty.run(cfg, [])
    assert "\n" not in str(error.value)
    assert not (tmp_path / "uncertainty").exists()


def test_a_level_choosing_a_missing_config_is_one_error_naming_it(tmp_path):
    levels = "[{name: nosuch, overrides: ['disturbance=nosuch']}]"
    with pytest.raises(ValueError) as error:
        _run_job(tmp_path, f"uncertainty.axes.population.levels={levels}")
    message = str(error.value)
    assert message.startswith("overrides ['disturbance=nosuch']: ") and "\n" not in message


def test_bad_population_entry_point_exits_2_with_one_line(tmp_path):
    command = [
        sys.executable,
        "-m",
        "pipelines.uncertainty",
        "uncertainty.axis=population",
        "uncertainty.controller=pid",
        "uncertainty.population.size=0",
        f"paths.artifacts_dir={tmp_path}",
    ]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("error: uncertainty job: uncertainty.population.size")
    assert len([line for line in lines if line.startswith("error")]) == 1


STUDY = [
    "uncertainty.population.size=3",
    "uncertainty.axes.population.subjects=2",
    "evaluation.duration_s=0.5",
    "logging.enabled=false",
]


def _run_job(tmp_path, *extra):
    overrides = [
        f"paths.artifacts_dir={tmp_path}",
        "uncertainty.axis=population",
        "uncertainty.controller=pid",
        *STUDY,
        *extra,
    ]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="uncertainty", overrides=overrides)
        return cfg, uncertainty.run(cfg, overrides)


def test_finished_cells_are_skipped_and_a_missing_one_resumes(tmp_path):
    cfg, first = _run_job(tmp_path)
    assert (first["run"], first["skipped"]) == (4, 0)  # 2 levels x 2 subjects
    folder = tmp_path / "uncertainty" / "cells" / "population"
    csvs = sorted(folder.rglob("*.csv"))
    assert [p.relative_to(folder).as_posix() for p in csvs] == [
        "sampled/pid/s01.csv",
        "sampled/pid/s02.csv",
        "segments_20pct/pid/s01.csv",
        "segments_20pct/pid/s02.csv",
    ]
    assert all(p.with_suffix(".npz").exists() for p in csvs)
    stamp = {p: p.stat().st_mtime_ns for p in csvs}
    _, again = _run_job(tmp_path)
    assert (again["run"], again["skipped"]) == (0, 4)
    assert all(p.stat().st_mtime_ns == stamp[p] for p in csvs)
    # A killed job leaves a cell without its CSV (written last, atomically) and at most
    # an atomic writer's temporary file: that cell runs again, the others do not.
    csvs[1].unlink()
    (csvs[1].parent / f".{csvs[1].name}.abc123.tmp").write_text("controller,se")
    _, resumed = _run_job(tmp_path)
    assert (resumed["run"], resumed["skipped"]) == (1, 3)
    assert uncertainty.planned_cell_files(cfg) == csvs
    # A changed config is a different cell: every cell runs again.
    _, changed = _run_job(tmp_path, "controllers.pid.kp.hip=250")
    assert (changed["run"], changed["skipped"]) == (4, 0)


def _planted_rows(
    controller,
    axis,
    level,
    subject,
    rmse,
    *,
    seed=None,
    diverged=False,
    step=1.0,
    disturbed=None,
    magnitude=0.0,
):
    rows = []
    for joint, value in zip(("hip", "knee", "ankle"), rmse, strict=True):
        rows.append({"joint": joint, "rmse_deg": value})
    rows.append({"joint": "average", "rmse_deg": float(np.mean(rmse))})
    common = {
        "controller": controller,
        "seed": seed,
        "axis": axis,
        "level": level,
        "subject_id": subject,
        "peak_error_deg": 1.0,
        "rms_torque_nm": 1.0,
        "peak_torque_nm": 1.0,
        "torque_step_nm": step,
        "diverged": diverged,
        "diverged_time_s": 1.0 if diverged else None,
        "height_m": 1.75,
        "mass_kg": 75.0,
        "disturbed_joint": disturbed,
        "disturbed_sides": None if disturbed is None else "right",
        "magnitude_nm": magnitude,
        "cell_key": "planted",
    }
    return pd.DataFrame([{**common, **row} for row in rows], columns=list(uncertainty.CELL_COLUMNS))


def test_aggregate_gathers_planted_cells_into_results(tmp_path):
    overrides = [
        f"paths.artifacts_dir={tmp_path}",
        *STUDY,
        "uncertainty.failure.rmse_bound_deg=2.0",
        "uncertainty.axes.population.subjects=1",
        "logging.enabled=true",
    ]
    cfg = compose_config("uncertainty", *overrides)
    cells = tmp_path / "uncertainty" / "cells"
    planted = {
        "population/sampled/pid/s01": _planted_rows(
            "pid", "population", "sampled", "s01", [1, 1, 1]
        ),
        # a joint above the bound fails the run, though the average is below it
        "population/segments_20pct/pid/s01": _planted_rows(
            "pid", "population", "segments_20pct", "s01", [0.1, 0.1, 2.5]
        ),
        "population/sampled/proposed/s01_seed0": _planted_rows(
            "proposed", "population", "sampled", "s01", [0.5, 0.5, 0.5], seed=0, diverged=True
        ),
        "disturbance/hip_right_50nm/pid/nominal": _planted_rows(
            "pid",
            "disturbance",
            "hip_right_50nm",
            "nominal",
            [3, 3, 3],
            disturbed="hip",
            magnitude=50.0,
        ),
        "disturbance/hip_right_25nm/pid/nominal": _planted_rows(
            "pid",
            "disturbance",
            "hip_right_25nm",
            "nominal",
            [0.1, 0.1, 0.1],
            disturbed="hip",
            magnitude=25.0,
        ),
    }
    for stem, frame in planted.items():
        (cells / stem).parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(cells / f"{stem}.csv", index=False)
    # not a cell of the configured study (subject s02 beyond subjects=1; a stray temp file)
    _planted_rows("pid", "population", "sampled", "s02", [9, 9, 9]).to_csv(
        cells / "population/sampled/pid/s02.csv", index=False
    )
    (cells / "population/sampled/pid/.s03.csv.x.tmp").write_text("half")
    result = uncertainty.aggregate(cfg)
    results = pd.read_csv(tmp_path / "uncertainty" / "results.csv")
    assert list(results.columns[:14]) == list(study_report.RESULTS_COLUMNS)
    assert "cell_key" not in results.columns
    assert len(results) == 5 * 4
    assert set(results["subject_id"]) == {"s01", "nominal"}
    failed = results[results["joint"] == "average"].set_index(["controller", "level"])["failed"]
    assert failed.to_dict() == {
        ("pid", "sampled"): False,
        ("pid", "segments_20pct"): True,
        ("proposed", "sampled"): True,
        ("pid", "hip_right_25nm"): False,
        ("pid", "hip_right_50nm"): True,
    }
    assert result["study"]["n_rollouts"] == 5
    magnitudes = pd.read_csv(tmp_path / "uncertainty" / "failure_magnitudes.csv")
    assert magnitudes["failure_magnitude_nm"].tolist() == [50.0]
    for name in ("table11.md", "table11.tex", "summary.csv", "verdicts.csv"):
        assert (tmp_path / "uncertainty" / name).exists()
    assert (tmp_path / "uncertainty" / "figures" / "rmse_boxes.png").exists()
    assert (tmp_path / "uncertainty" / "figures" / "failure_magnitude.png").exists()
    components = entity_components(tmp_path / "rerun" / "uncertainty.rrd")
    assert {"/uncertainty/population/pid", "/uncertainty/disturbance/pid"} <= set(components)


def _results(spec, bound=2.0):
    """Planted results: ``spec`` maps (controller, level) to a list of per-run
    (average rmse, torque step, diverged)."""
    frames = []
    for (controller, level), runs in spec.items():
        for i, (rmse, step, diverged) in enumerate(runs):
            frames.append(
                _planted_rows(
                    controller,
                    "friction",
                    level,
                    f"s{i + 1:02d}",
                    [rmse] * 3,
                    step=step,
                    diverged=diverged,
                )
            )
    return study_report.with_failure(pd.concat(frames, ignore_index=True), bound)


def test_table11_median_iqr_and_failure_rate_on_planted_data():
    rmse = [0.1, 0.2, 0.4, 0.8, 3.0]
    results = _results({("pid", "none"): [(r, 2.0 + i, False) for i, r in enumerate(rmse)]})
    summary = study_report.level_summary(results).iloc[0]
    q1, median, q3 = np.percentile(rmse, [25, 50, 75])
    assert (summary.rmse_median_deg, summary.rmse_q1_deg, summary.rmse_q3_deg) == (
        pytest.approx(median),
        pytest.approx(q1),
        pytest.approx(q3),
    )
    assert summary.failure_rate == pytest.approx(1 / 5)  # 3.0 deg > the 2 deg bound
    assert summary.torque_step_median_nm == pytest.approx(4.0)
    markdown, latex = study_report.table11(results)
    assert (
        f"| friction | none | pid | 5 | {median:.3g} [{q1:.3g}, {q3:.3g}] | 0.20 | 4 |" in markdown
    )
    assert "\\begin{tabular}" in latex and "0.20" in latex


RULE = {"proposed": "proposed", "baselines": ["smc", "lqr"], "level_fraction": 0.5}


def _three(rmse, step, diverged=(False, False, False)):
    return [(rmse, step, d) for d in diverged]


def test_verdict_holds_when_the_proposed_controller_beats_both_baselines():
    results = _results(
        {
            ("proposed", "none"): _three(0.1, 1.0),
            ("smc", "none"): _three(0.2, 1.0),
            ("lqr", "none"): _three(0.3, 5.0),
            ("proposed", "high"): _three(0.5, 1.0),
            ("smc", "high"): _three(0.4, 1.0, (True, False, False)),  # fails more often
            ("lqr", "high"): _three(0.1, 1.0, (True, True, False)),
        }
    )
    verdict = study_report.axis_verdicts(results, RULE).iloc[0]
    assert verdict["holds"] is True or verdict["holds"] == True  # noqa: E712
    assert (verdict["wins_smc"], verdict["wins_lqr"]) == (2, 2)
    (line,) = study_report.verdict_lines(results, RULE)
    assert "the thesis holds" in line and "At `high`: proposed 0.5 deg, 0% failed" in line


def test_verdict_fails_when_a_baseline_is_better_or_the_torque_rougher():
    results = _results(
        {
            ("proposed", "none"): _three(0.1, 9.0),  # lower RMSE but a rougher torque
            ("smc", "none"): _three(0.2, 1.0),
            ("lqr", "none"): _three(0.3, 1.0),
            ("proposed", "high"): _three(0.5, 1.0, (True, False, False)),
            ("smc", "high"): _three(0.9, 1.0),  # never fails
            ("lqr", "high"): _three(0.4, 0.5),
        }
    )
    verdict = study_report.axis_verdicts(results, RULE).iloc[0]
    assert verdict["holds"] == False  # noqa: E712
    assert (verdict["wins_smc"], verdict["wins_lqr"]) == (0, 0)
    (line,) = study_report.verdict_lines(results, RULE)
    assert "the thesis does not hold" in line
    # Without a baseline's runs the axis is not evaluated rather than won.
    partial = results[results["controller"] != "lqr"]
    assert "not evaluated" in study_report.verdict_lines(partial, RULE)[0]


def test_randomisation_line_says_whether_the_population_trained_scheduler_helps():
    rule = {**RULE, "randomised": "proposed_population"}
    better = _results(
        {
            ("proposed", "none"): _three(0.3, 1.0),
            ("proposed_population", "none"): _three(0.2, 1.0),
            ("proposed", "high"): _three(0.5, 1.0, (True, False, False)),
            ("proposed_population", "high"): _three(0.6, 1.0),  # fails less often
        }
    )
    (line,) = study_report.randomisation_lines(better, rule)
    assert "domain randomisation helps" in line and "at 2/2 levels" in line
    assert "At `high`: proposed_population 0.6 deg, 0% failed" in line
    worse = _results(
        {
            ("proposed", "none"): _three(0.2, 1.0),
            ("proposed_population", "none"): _three(0.2, 1.0),  # a tie is no win
            ("proposed", "high"): _three(0.5, 1.0),
            ("proposed_population", "high"): _three(0.4, 2.0),  # lower RMSE, rougher torque
        }
    )
    (line,) = study_report.randomisation_lines(worse, rule)
    assert "does not help" in line and "at 0/2 levels" in line
    # Not run, or not asked for: no line.
    assert study_report.randomisation_lines(worse[worse["controller"] == "proposed"], rule) == []
    assert study_report.randomisation_lines(better, {**RULE, "randomised": None}) == []
    assert study_report.randomisation_lines(better, RULE) == []


def test_report_section_reads_results_and_the_rule(tmp_path):
    out = tmp_path / "uncertainty"
    assert "Not evaluated" in study_report.uncertainty_section(out, tmp_path / "report")
    results = _results(
        {
            ("proposed", "none"): _three(0.1, 1.0),
            ("smc", "none"): _three(0.2, 1.0),
            ("lqr", "none"): _three(0.3, 1.0),
        }
    )
    out.mkdir()
    results.drop(columns=["cell_key"]).to_csv(out / "results.csv", index=False)
    (out / "study.json").write_text(
        '{"verdict": {"proposed": "proposed", "baselines": ["smc", "lqr"], "level_fraction": 0.5},'
        ' "failure": {"rmse_bound_deg": 2.0}, "n_rollouts": 9}'
    )
    section = study_report.uncertainty_section(out, tmp_path / "report")
    assert section.startswith("## The paper's thesis under uncertainty")
    assert "**friction**: the thesis holds" in section and "9 rollouts" in section


def _plain(cfg):
    from omegaconf import OmegaConf

    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    return plain


def test_a_levels_group_choice_swapped_in_is_its_full_composition(tmp_path):
    """The cell's config with a level's group choice swapped in as a node equals the
    primary config composed with it: every level of the closed loop's uncertainty axes
    (friction, sensing, actuation, human) for a controller with a group override of its
    own; a job's override of the group keeps that axis composed in full."""
    job = [f"paths.artifacts_dir={tmp_path}", "uncertainty.population.size=3"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        base = compose(config_name="uncertainty", overrides=job)
        levels = uncertainty.axis_levels(base.uncertainty)
        controllers = uncertainty.controller_overrides(base.uncertainty)
        axes = ("friction", "sensing", "actuation", "human", "disturbance")
        for name, extra, checked in (
            ("smc_oracle", [], axes),
            ("pid", ["friction.coulomb_nm.hip=1.5"], ("friction",)),
        ):
            configs = uncertainty.CellConfigs([*job, *extra])
            for axis in checked:
                for level in levels[axis][:2] if axis == "disturbance" else levels[axis]:
                    overrides = [*job, *extra, *controllers[name], *level.overrides]
                    full = compose(config_name="uncertainty", overrides=overrides)
                    with configs.cell_config(level, None, controllers[name]) as cfg:
                        assert _plain(cfg) == _plain(full), (name, level.name)
                        if extra:
                            assert cfg.friction.coulomb_nm.hip == 1.5
            swapped = {k for k, node in configs._nodes.items() if node is not None}
            expected = {g for g, _ in configs._nodes} - ({"friction"} if extra else set())
            assert {g for g, _ in swapped} == expected
        assert len(swapped) == 0 and base.friction.coulomb_nm.hip == 0.0
