"""Every stage against its floor (`make bench`): the floor arithmetic and the verdicts on
planted `make reproduce` records and rollout files."""

import json

import numpy as np
import pytest

from sts_repro.bench.floors import controller_rate, judge, stage_floors
from sts_repro.bench.markdown import _floor_lines

RATES = [
    {"controller": "pid", "steps_per_s": 10_000.0},
    {"controller": "smc", "steps_per_s": 5_000.0},
]
TICK_S = 0.001


def _rollout(path, controller, duration_s, every_s=TICK_S):
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.arange(0.0, duration_s + every_s / 2, every_s)
    np.savez_compressed(path, t=t, controller=np.array(controller))


def _plant(tmp_path, times, stamps=None):
    (tmp_path / "reproduce_timing.json").write_text(
        json.dumps(
            {
                stage: {"skipped": wall is None, **({} if wall is None else {"wall_time_s": wall})}
                for stage, wall in times.items()
            }
        )
    )
    for stage, wall in (stamps or {}).items():
        (tmp_path / ".stamps").mkdir(exist_ok=True)
        (tmp_path / ".stamps" / f"{stage}.json").write_text(json.dumps({"wall_time_s": wall}))
    # evaluate: full-rate files, 2000 PID steps (0.2 s) + 1000 SMC steps (0.2 s), one core
    _rollout(tmp_path / "evaluation" / "pid.npz", "pid", 2.0)
    _rollout(tmp_path / "evaluation" / "smc.npz", "smc", 1.0)
    # the study: thinned to 100 Hz, on two workers; smc_oracle runs at smc's speed
    cells = tmp_path / "uncertainty" / "cells" / "friction" / "none"
    _rollout(cells / "smc_oracle" / "nominal.npz", "smc_oracle", 2.0, 0.01)
    _rollout(cells / "pid" / "nominal.npz", "pid", 2.0, 0.01)
    (tmp_path / "uncertainty" / "jobs").mkdir(parents=True)
    (tmp_path / "uncertainty" / "jobs" / "multirun.yaml").write_text(
        "hydra:\n  launcher:\n    n_jobs: 2\n"
    )


def _rows(tmp_path, training=None, cpus=2):
    rows = stage_floors(tmp_path, RATES, training or {}, TICK_S, cpus)
    return {r["stage"]: r for r in rows}


def test_rollout_floors_are_steps_at_the_controllers_speed_over_the_cores(tmp_path):
    _plant(tmp_path, {"evaluate": 0.5, "uncertainty": 0.45})
    rows = _rows(tmp_path)
    evaluate, study = rows["evaluate"], rows["uncertainty"]
    assert evaluate["floor_s"] == pytest.approx(0.4) and evaluate["cores"] == 1
    assert evaluate["rollouts"] == 2 and evaluate["simulated_s"] == pytest.approx(3.0)
    # (2000 / 5000 + 2000 / 10000) s over 2 workers
    assert study["floor_s"] == pytest.approx(0.3) and study["cores"] == 2
    assert study["stand_ins"] == {"smc_oracle": "smc"}
    assert evaluate["floor_ratio"] == pytest.approx(1.25) and evaluate["meets_target"]
    assert study["floor_ratio"] == pytest.approx(1.5) and study["meets_target"]
    # one worker on a one-core machine: the floor doubles
    assert _rows(tmp_path, cpus=1)["uncertainty"]["floor_s"] == pytest.approx(0.6)


def test_a_stage_just_over_its_target_is_judged_no(tmp_path):
    _plant(tmp_path, {"evaluate": 0.4 * 1.26, "uncertainty": 0.3 * 1.51})
    rows = _rows(tmp_path)
    assert rows["evaluate"]["meets_target"] is False
    assert rows["uncertainty"]["meets_target"] is False
    assert judge("sweep", 1.26, {"floor_s": 1.0})["meets_target"] is False
    assert judge("sweep", 1.24, {"floor_s": 1.0})["meets_target"] is True
    lines = "\n".join(_floor_lines(list(rows.values())))
    assert "| evaluate |" in lines and lines.count("| no |") == 2 and "| yes |" not in lines


def test_training_floor_and_stages_without_a_floor(tmp_path):
    _plant(
        tmp_path,
        {"reference": None, "train": 300.0, "tune": 50.0, "report": 9.0},
        stamps={"reference": 12.0},
    )
    training = {"train": [{"floor_minutes": 2.0}, {"floor_minutes": 1.0}]}
    rows = _rows(tmp_path, training)
    assert rows["train"]["floor_s"] == pytest.approx(180.0)
    assert rows["train"]["floor_ratio"] == pytest.approx(300.0 / 180.0)
    assert rows["train"]["meets_target"] is False
    assert rows["reference"]["wall_time_s"] == 12.0
    assert rows["reference"]["time_source"].startswith("skipped")
    for stage in ("reference", "tune", "report"):
        assert rows[stage]["floor_s"] is None and rows[stage]["meets_target"] is None
    # a training group the benchmark did not time has no floor, so neither has the stage
    rows = _rows(tmp_path, {"train": [{"floor_minutes": 2.0}, {"floor_minutes": None}]})
    assert rows["train"]["floor_s"] is None and rows["train"]["meets_target"] is None
    assert "train_population" not in rows  # no time: not listed


def test_a_controller_the_bench_does_not_run_takes_a_stand_in():
    rates = {"pid": 10.0, "smc": 5.0, "mfac": 2.0}
    assert controller_rate("pid", rates) == (10.0, "pid")
    assert controller_rate("rbf_mfac_active", rates) == (2.0, "mfac")
    assert controller_rate("impedance", rates) == (5.0, "median")
