"""`make bench` at tiny sizes: every section of bench.json is there with its keys and types
(the timings themselves are this machine's and not checked)."""

from __future__ import annotations

import json
import os

import pytest
from hydra import compose, initialize_config_dir

from sts_repro.artifacts import write_json
from sts_repro.bench import run
from sts_repro.bench.co_load import busy_core
from sts_repro.bench.markdown import _training_target_lines, render_markdown
from sts_repro.bench.td3 import training_targets

from .conftest import CONF_DIR

# Tests share 2 cores with other work: one torch thread avoids OpenMP spin-waits.
pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY_BENCH = [
    "evaluation.duration_s=0.2",
    "bench.repeats=1",
    "bench.raw_steps=100",
    "bench.chunk_steps=100",
    "bench.settle_s=0.01",
    "bench.tick_calls=10",
    "bench.scheduler_calls=10",
    "bench.td3_updates=4",
    "bench.td3_threads=[1]",
    "bench.td3_seeds=[2]",
    "bench.co_load_updates=3",
]
TINY_TD3 = [
    "env.duration_s=0.1",
    "td3.batch_size=8",
    "td3.actor_hidden=[8]",
    "td3.critic_hidden=[8]",
]

RAW_KEYS = {
    "python_loop_steps_per_s": float,
    "c_loop_steps_per_s": float,
    "mean_contacts": float,
    "seat_contact": bool,
}
ROW_KEYS = {
    "controller": str,
    "note": str,
    "steps_per_s": float,
    "best_steps_per_s": float,
    "ratio_to_raw_c": float,
    "ratio_to_raw_python": float,
    "best_ratio_to_raw_c": float,
    "best_ratio_to_raw_python": float,
    "target": float,
    "meets_target_c": bool,
    "meets_target_python": bool,
    "tick_us": float,
    "physics_us": float,
    "loop_env_us": float,
    "controller_in_loop_us": float,
    "replay_exact": bool,
    "ticks": int,
    "diverged": bool,
    "controller_call_us": float,
}
SCHEDULER_KEYS = {"actor_us": float, "gain_update_us": float, "scheduler_per_tick_us": float}


def assert_keys_and_types(record: dict, expected: dict[str, type], where: str) -> None:
    assert set(record) == set(expected), where
    for key, kind in expected.items():
        assert isinstance(record[key], kind), f"{where}.{key}: {type(record[key]).__name__}"


@pytest.fixture(scope="module")
def bench_json(tmp_path_factory):
    from sts_repro.stages.reference import run as reference_run

    root = tmp_path_factory.mktemp("bench")
    base = [f"paths.artifacts_dir={root}"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        reference_run(compose(config_name="reference", overrides=base))
        cfg = compose(config_name="bench", overrides=[*base, *TINY_BENCH])
        train_cfg = compose(config_name="train", overrides=[*base, *TINY_TD3])
    # Records of earlier runs the bench reports: a reproduce stamp, a stage's timing.json
    # and a seed's training summary.
    write_json(root / ".stamps" / "reference.json", {"key": "k", "wall_time_s": 4.5})
    write_json(root / "reference" / "timing.json", {"stage": "reference", "wall_time_s": 4.0})
    write_json(root / "training" / "seed_0" / "training_summary.json", {"seed": 0})
    result = run(cfg, train_cfg)
    out = root / "bench"
    assert (out / "BENCH.md").read_text().startswith("# Benchmark")
    written = json.loads((out / "bench.json").read_text())
    assert set(written) == set(result)
    return written


def test_bench_json_has_every_section(bench_json):
    assert set(bench_json) == {
        "machine",
        "settings",
        "raw",
        "closed_loop",
        "td3",
        "co_load",
        "td3_last_training",
        "td3_training_targets",
        "stages",
        "stage_floors",
        "floor_ratio",
        "bench_wall_time_s",
    }
    assert isinstance(bench_json["bench_wall_time_s"], float)
    # the planted reproduce stamp: the reference stage, listed with no floor
    assert bench_json["floor_ratio"] == {"reference": None}
    assert bench_json["stage_floors"][0]["wall_time_s"] == 4.5
    machine = bench_json["machine"]
    assert {"platform", "cpus", "python", "date_utc", "mujoco", "torch"} <= set(machine)
    assert bench_json["settings"]["repeats"] == 1 and bench_json["settings"]["td3_threads"] == [1]
    assert bench_json["settings"]["td3_seeds"] == [2]


def test_raw_section_has_both_postures(bench_json):
    assert set(bench_json["raw"]) == {"seated", "standing"}
    for posture, record in bench_json["raw"].items():
        assert_keys_and_types(record, RAW_KEYS, f"raw.{posture}")
    assert bench_json["raw"]["seated"]["seat_contact"]
    assert not bench_json["raw"]["standing"]["seat_contact"]


def test_closed_loop_section_has_a_row_per_controller(bench_json):
    closed = bench_json["closed_loop"]
    assert {k for k in closed if k != "rows"} == {
        "raw_python_loop_steps_per_s",
        "raw_c_loop_steps_per_s",
        "best_raw_python_loop_steps_per_s",
        "best_raw_c_loop_steps_per_s",
        "episode_s",
    }
    assert closed["episode_s"] == pytest.approx(0.2)
    rows = {row["controller"]: row for row in closed["rows"]}
    assert list(rows) == ["pid", "lqr", "smc", "mfac", "proposed"]
    for name, row in rows.items():
        expected = {**ROW_KEYS, **SCHEDULER_KEYS} if name == "proposed" else ROW_KEYS
        assert_keys_and_types(row, expected, f"closed_loop.rows.{name}")
        assert row["ticks"] == 200 and row["replay_exact"] and not row["diverged"]
    assert rows["proposed"]["note"].startswith("untrained actor 3x6-8-3")


def test_td3_section_has_the_env_and_every_update_variant(bench_json):
    td3 = bench_json["td3"]
    assert set(td3) == {"env", "update"}
    assert_keys_and_types(
        td3["env"],
        {"arrays_frames_per_s": float, "torchrl_frames_per_s": float, "ticks_per_step": float},
        "td3.env",
    )
    update = td3["update"]
    assert set(update) == {
        "batch_size",
        "hidden",
        "agents_per_seed",
        "policy_delay",
        "results",
        "seed_groups",
    }
    assert update["batch_size"] == 8 and update["hidden"] == [8] and update["agents_per_seed"] == 3
    assert {(r["seeds"], r["variant"]) for r in update["results"]} == {
        (1, "torchrl/agent_group_mlp"),
        (1, "torchrl/multiagent_mlp"),
        (1, "plain"),
        (2, "torchrl/agent_group_mlp"),
        (2, "plain"),
    }
    for r in update["results"]:
        assert_keys_and_types(
            r,
            {
                "threads": int,
                "seeds": int,
                "variant": str,
                "ms_per_update": float,
                "updates_per_s": float,
            },
            "td3.update.results",
        )
    assert [g["seeds"] for g in update["seed_groups"]] == [1, 2]
    for g in update["seed_groups"]:
        assert_keys_and_types(
            g,
            {
                "threads": int,
                "seeds": int,
                "ms_per_update": float,
                "ms_per_seed_update": float,
                "separate_processes_ms": float,
                "plain_ms": float,
                "plain_ms_per_seed": float,
                "overhead_over_plain": float,
            },
            "td3.update.seed_groups",
        )


def _summary(seed, group, wall_s, cpu=1.98, episodes=100, updates=49_745, env_s=120.0):
    return {
        "seed": seed,
        "group": list(group),
        "episodes": episodes,
        "updates": updates,
        "wall_time_s": wall_s,
        "cpu_utilisation": cpu,
        "torch_threads": 2,
        "timing_s": {"env_s": env_s, "act_s": 0.0, "buffer_s": 0.0, "update_s": 0.0},
    }


def test_training_targets_judge_each_group_on_its_last_seed():
    five, three = (0, 1, 2, 3, 4), (0, 1, 2)
    runs = [_summary(k, five, 950.0 + k) for k in five]  # last seed: 954 s = 15.9 min
    runs[2]["wall_time_s"] = 962.0  # 16.03 min: the group's time, just over
    update = {"seed_groups": [{"threads": 2, "seeds": 5, "plain_ms": 12.0}]}
    (row,) = training_targets(runs, update)
    assert row["group"] == list(five) and row["seeds"] == 5
    assert row["minutes"] == pytest.approx(962.0 / 60)
    assert row["minutes_target"] == 16.0 and row["meets_minutes_target"] is False
    assert row["meets_cpu_target"] is True
    assert row["floor_minutes"] == pytest.approx((49_745 * 12.0 / 1e3 + 120.0) / 60)

    (row,) = training_targets([_summary(0, three, 659.0, cpu=1.85)], update)
    assert row["minutes_target"] == 11.0 and row["meets_minutes_target"] is True
    assert row["meets_cpu_target"] is False
    assert row["floor_minutes"] is None  # the benchmark timed no 3-seed plain update

    # Not the paper's budget, or a size without a target: reported, not judged.
    (short,) = training_targets([_summary(0, five, 60.0, episodes=5)], update)
    assert short["meets_minutes_target"] is None and short["meets_cpu_target"] is None
    (pair,) = training_targets([_summary(0, (0, 1), 500.0)], None)
    assert pair["minutes_target"] is None and pair["meets_cpu_target"] is True


def test_bench_md_shows_the_training_targets():
    five = (0, 1, 2, 3, 4)
    rows = training_targets([_summary(k, five, 1020.0) for k in five], None)
    text = "\n".join(_training_target_lines(rows))
    assert "5 seeds <= 16 min, 3 seeds <= 11 min" in text and "CPU >= 190 %" in text
    assert "| 0, 1, 2, 3, 4 | 100 | 17.0 | 16 | no | 198 % | yes | - |" in text


def test_records_of_earlier_runs(bench_json):
    assert bench_json["td3_training_targets"] == []  # the summary written has no group
    (summary,) = bench_json["td3_last_training"]
    assert summary["seed"] == 0 and summary["file"].endswith("training_summary.json")
    stages = bench_json["stages"]
    assert stages["reproduce"] == {"reference": 4.5}
    assert stages["timing_json"] == [
        {"file": "reference/timing.json", "stage": "reference", "wall_time_s": 4.0}
    ]


def test_co_load_runs_the_thread_choice_and_each_count_idle_and_beside_a_busy_core(bench_json):
    co = bench_json["co_load"]
    assert co["updates"] == 3 and co["seeds"] == bench_json_train_seeds()
    rows = co["rows"]
    assert [r["torch_threads"] for r in rows] == [[1, 2], [1], [2]]
    for r in rows:
        for phase in ("idle", "co_load"):
            probe = r[phase]
            assert_keys_and_types(
                probe,
                {
                    "ms_per_update": float,
                    "ms_per_agent_step": float,
                    "updates": int,
                    "steps_at_torch_threads": dict,
                },
                f"co_load.{phase}",
            )
            assert probe["updates"] >= 3
            assert sum(probe["steps_at_torch_threads"].values()) == probe["updates"]
        assert r["slowdown"] == pytest.approx(
            r["co_load"]["ms_per_update"] / r["idle"]["ms_per_update"]
        )
    assert rows[2]["idle"]["steps_at_torch_threads"] == {"2": rows[2]["idle"]["updates"]}
    assert co["co_load_slowdown"] == rows[0]["slowdown"]
    assert co["meets_co_load_target"] == (co["co_load_slowdown"] <= co["co_load_target"])
    assert co["idle_ratio_to_two_threads"] == pytest.approx(
        rows[0]["idle"]["ms_per_update"] / rows[2]["idle"]["ms_per_update"]
    )
    text = render_markdown(bench_json)
    assert "### Training beside a busy core" in text
    assert f"`co_load_slowdown` {co['co_load_slowdown']:.2f}" in text


def bench_json_train_seeds() -> list[int]:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return list(compose(config_name="train").train.seeds)


def test_the_busy_core_runs_only_inside_its_block():
    with busy_core() as process:
        assert process.poll() is None  # spinning
        assert os.getpriority(os.PRIO_PROCESS, process.pid) == 19
    assert process.poll() is not None


def test_a_governed_run_is_floored_at_the_thread_count_most_of_its_steps_ran_at():
    five = (0, 1, 2, 3, 4)
    run = {**_summary(0, five, 900.0), "torch_threads": [1, 2]}
    run["steps_at_torch_threads"] = {"1": 40_000, "2": 9_745}
    update = {
        "seed_groups": [
            {"threads": 1, "seeds": 5, "plain_ms": 20.0},
            {"threads": 2, "seeds": 5, "plain_ms": 12.0},
        ]
    }
    (row,) = training_targets([run], update)
    assert row["floor_minutes"] == pytest.approx((49_745 * 20.0 / 1e3 + 120.0) / 60)
