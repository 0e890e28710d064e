"""``BENCH.md``: the benchmark's ``bench.json`` as Markdown tables and prose."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sts_repro.bench.closed_loop import MODEL_BASED_TARGET, NON_LEARNING_TARGET
from sts_repro.bench.floors import STAGE_FLOOR_TARGET, STUDY_FLOOR_TARGET
from sts_repro.bench.td3 import (
    PAPER_EPISODES,
    SEED_GROUP_OVERHEAD_TARGET,
    TRAINING_CPU_TARGET,
    TRAINING_MINUTES_TARGET,
)
from sts_repro.report.tables import markdown_table


def _fmt(x: float | None, digits: int = 0) -> str:
    if x is None:
        return "-"
    return f"{x:,.{digits}f}"


def _percent(share: float | None) -> str:
    """A CPU utilisation (1.0 = one core) as a percentage, ``-`` when absent."""
    return "-" if share is None else f"{100 * share:.0f} %"


def _verdict(met: bool | None) -> str:
    return "-" if met is None else ("yes" if met else "no")


def _training_target_lines(rows: list[Mapping[str, Any]]) -> list[str]:
    """The last ``make train``'s groups against the training targets
    (:func:`sts_repro.bench.td3.training_targets`)."""
    if not rows:
        return []
    targets = ", ".join(f"{k} seeds <= {m:g} min" for k, m in TRAINING_MINUTES_TARGET.items())
    lines = [
        "",
        f"Training targets, on the paper's budget ({PAPER_EPISODES} episodes a seed) in one "
        f"group: {targets} of training loop; CPU >= {100 * TRAINING_CPU_TARGET:.0f} %. "
        "Floor: the run's number of updates of plain batched PyTorch of the group's size at "
        "this benchmark's speed, plus the run's env stepping (the machine's speed drifts "
        "between the run and the benchmark).",
        "",
    ]
    table = [
        [
            ", ".join(str(s) for s in r["group"]),
            str(r["episodes"]),
            f"{r['minutes']:.1f}",
            _fmt(r["minutes_target"], 0),
            _verdict(r["meets_minutes_target"]),
            _percent(r["cpu_utilisation"]),
            _verdict(r["meets_cpu_target"]),
            _fmt(r["floor_minutes"], 1),
        ]
        for r in rows
    ]
    header = [
        "group",
        "episodes",
        "training min",
        "target min",
        "met",
        "CPU",
        "CPU met",
        "floor min",
    ]
    return lines + markdown_table(header, table).splitlines()


def _co_load_lines(co_load: Mapping[str, Any] | None) -> list[str]:
    """Training beside a busy core (:func:`sts_repro.bench.co_load.co_load_benchmark`)."""
    if not co_load:
        return []
    lines = [
        "",
        "### Training beside a busy core",
        "",
        f"{co_load['updates']} updates of the group of seeds "
        f"{', '.join(str(s) for s in co_load['seeds'])} in the training loop "
        "(`sts_repro.bench.co_load`, wall-clock; after one discarded warm-up probe), "
        "idle and right after beside one "
        "pure-Python busy loop at `nice -n 19` that the benchmark starts and stops; "
        f"1-min load average before the first run {co_load['load_average_1min']:.2f}. "
        "Threads `[1, 2]`: the training's choice (`train.torch_threads`), timed blocks of "
        "its own steps at each count, then the faster. Targets: beside the busy core an "
        f"update <= {co_load['co_load_target']:g}x its idle time; idle <= "
        f"{co_load['idle_target']:g}x two fixed threads'.",
        "",
    ]
    rows = [
        [
            str(r["torch_threads"]),
            f"{r['idle']['ms_per_update']:.2f}",
            f"{r['co_load']['ms_per_update']:.2f}",
            f"{r['slowdown']:.2f}",
            f"{r['idle']['ms_per_agent_step']:.2f}",
            f"{r['co_load']['ms_per_agent_step']:.2f}",
            ", ".join(f"{n}: {k}" for n, k in r["co_load"]["steps_at_torch_threads"].items()),
        ]
        for r in co_load["rows"]
    ]
    lines += markdown_table(
        [
            "torch threads",
            "idle ms/update",
            "busy core ms/update",
            "slowdown",
            "idle ms/agent step",
            "busy core ms/agent step",
            "busy core: steps at threads",
        ],
        rows,
    ).splitlines()
    idle_ratio = co_load["idle_ratio_to_two_threads"]
    lines += [
        "",
        f"`co_load_slowdown` {co_load['co_load_slowdown']:.2f} (target met: "
        f"{_verdict(co_load['meets_co_load_target'])}); idle against two fixed threads "
        f"{_fmt(idle_ratio, 2)} (target met: {_verdict(co_load['meets_idle_target'])}).",
    ]
    return lines


def _header_lines(result: Mapping[str, Any]) -> list[str]:
    """The title and the machine, versions and clock the figures were taken on; the raw
    MuJoCo section's heading."""
    m = result["machine"]
    s = result["settings"]
    return [
        "# Benchmark",
        "",
        f"{m['date_utc']} UTC; {m.get('cpu_model', m['processor'])}, {m['cpus']} CPUs; "
        f"{m['platform']}; Python {m['python']}, "
        f"MuJoCo {m['mujoco']}, numba {m['numba']}, numpy {m['numpy']}, torch {m['torch']}. "
        f"1-min load average at the start: {m.get('load_average_1min', float('nan')):.2f}. "
        "The machine is shared: figures are medians of "
        f"{s['repeats']} interleaved repeats, ratios taken within a repeat, and timed in "
        + (
            "CPU time of this process (`time.process_time`: what the code costs, not the "
            "waiting for a core that other processes hold)."
            if s.get("clock", "process") == "process"
            else "wall-clock time."
        ),
        "",
        "## Raw MuJoCo (`mj_step`, constant controls)",
        "",
        f"From a posture held by a stiff PD for {s['settle_s']} s, then its torques frozen; "
        f"restarted every {s['chunk_steps']} steps, {s['raw_steps']} steps per figure.",
        "",
    ]


def _raw_lines(result: Mapping[str, Any]) -> list[str]:
    """The raw MuJoCo table: steps/s of the Python and the C loop per posture."""
    rows = [
        [
            key,
            "yes" if r["seat_contact"] else "no",
            f"{r['mean_contacts']:.1f}",
            _fmt(r["python_loop_steps_per_s"]),
            _fmt(r["c_loop_steps_per_s"]),
            f"{r['python_loop_steps_per_s'] / r['c_loop_steps_per_s']:.2f}",
        ]
        for key, r in result["raw"].items()
    ]
    return markdown_table(
        [
            "posture",
            "seat contact",
            "contacts",
            "Python loop, steps/s",
            "C loop `mj_step(m, d, n)`, steps/s",
            "Python / C",
        ],
        rows,
        left=2,
    ).splitlines()


def _closed_loop_lines(result: Mapping[str, Any]) -> list[str]:
    """The closed loop's rates against the raw rate and their targets."""
    cl = result["closed_loop"]
    lines = [
        "",
        f"## Closed loop (one {cl['episode_s']:g} s episode through "
        "`sts_repro.evaluation.rollout.simulate`)",
        "",
        "Raw reference measured beside every closed loop, seated posture: "
        f"C loop {_fmt(cl['raw_c_loop_steps_per_s'])} "
        f"(best {_fmt(cl['best_raw_c_loop_steps_per_s'])}) steps/s, the physical limit; Python "
        f"loop {_fmt(cl['raw_python_loop_steps_per_s'])} "
        f"(best {_fmt(cl['best_raw_python_loop_steps_per_s'])}) steps/s, the ceiling of any "
        "closed loop that returns to Python every tick. Target: PID, LQR, (RBF-)MFAC >= "
        f"{NON_LEARNING_TARGET:.0%}, SMC and proposed >= {MODEL_BASED_TARGET:.0%} of raw C.",
        "",
    ]
    rows = []
    for r in cl["rows"]:
        rows.append(
            [
                r["controller"],
                f"{_fmt(r['steps_per_s'])} ({_fmt(r['best_steps_per_s'])})",
                f"{r['ratio_to_raw_c']:.3f} ({r['best_ratio_to_raw_c']:.3f})",
                f"{r['ratio_to_raw_python']:.3f} ({r['best_ratio_to_raw_python']:.3f})",
                f"{r['target']:.2f}",
                ("yes" if r["meets_target_c"] else "no")
                + " / "
                + ("yes" if r["meets_target_python"] else "no"),
                "diverged" if r["diverged"] else "ok",
            ]
        )
    lines += markdown_table(
        [
            "controller",
            "steps/s median (best)",
            "/ raw C median (best)",
            "/ raw Python median (best)",
            "target",
            "met on median (C / Python)",
            "episode",
        ],
        rows,
    ).splitlines()
    lines += [
        "",
        "Median: of the per-repeat ratios (closed loop over the raw rate measured just before "
        "it). Best: the fastest closed-loop repeat over the fastest raw repeat (each one's "
        "least-disturbed run).",
    ]
    notes = [r for r in cl["rows"] if r["note"]]
    for r in notes:
        lines += ["", f"`{r['controller']}` gain scheduler: {r['note']}."]
    return lines


def _tick_time_lines(result: Mapping[str, Any]) -> list[str]:
    """Where a closed-loop tick's time goes: physics, loop + env, controller."""
    cl = result["closed_loop"]
    lines = [
        "",
        "### Where a tick's time goes (us per 1 kHz tick)",
        "",
        "physics: a bare Python `mj_step` loop replaying the run's torques (the same "
        "trajectory); loop + env: the same replay through `simulate` (the compiled ClosedLoop "
        "tick, dm-control `Environment.step` every 20 ticks with a scheduler, recording) "
        "minus physics; "
        "controller: the closed loop minus that replay (for the proposed, the TD3 scheduler "
        "and gain updates included).",
        "",
    ]
    rows = [
        [
            r["controller"],
            f"{r['tick_us']:.2f}",
            f"{r['physics_us']:.2f}",
            f"{r['loop_env_us']:.2f}",
            f"{r['controller_in_loop_us']:.2f}",
            "yes" if r["replay_exact"] else "NO",
        ]
        for r in cl["rows"]
    ]
    lines += markdown_table(
        ["controller", "tick", "physics", "loop + env", "controller", "replay exact"], rows
    ).splitlines()
    return lines


def _controller_cost_lines(result: Mapping[str, Any]) -> list[str]:
    """Each controller's per-tick cost in isolated calls (and its TD3 scheduler's)."""
    s = result["settings"]
    cl = result["closed_loop"]
    lines = [
        "",
        "### Per-tick controller cost (isolated calls)",
        "",
        f"`torque()` on {s['tick_calls']} recorded states, the harness loop subtracted; the TD3 "
        "actor (observation + numpy MLP) and the gain update run once per 20-tick agent step.",
        "",
    ]
    rows = []
    for r in cl["rows"]:
        sched = r.get("actor_us")
        rows.append(
            [
                r["controller"],
                f"{r['controller_call_us']:.2f}",
                "-" if sched is None else f"{r['actor_us']:.1f}",
                "-" if sched is None else f"{r['gain_update_us']:.1f}",
                f"{r['controller_call_us'] + r.get('scheduler_per_tick_us', 0.0):.2f}",
            ]
        )
    lines += markdown_table(
        [
            "controller",
            "torque() us/tick",
            "actor us/call (50 Hz)",
            "gain update us/call",
            "total us/tick (amortised)",
        ],
        rows,
    ).splitlines()
    return lines


def _td3_lines(result: Mapping[str, Any]) -> list[str]:
    """The TD3 section: the environment's frame rates and the seed group's updates."""
    s = result["settings"]
    lines = ["", "## TD3 training", ""]
    td3 = result.get("td3")
    if td3 is None:
        lines.append("Not run (`bench.td3=false` or no train config).")
    else:
        env = td3["env"]
        lines += [
            "Wall-clock, from `sts_repro.bench.td3.bench_env` and "
            "`sts_repro.bench.td3.bench_update`. "
            f"Environment (random actions, {s['env_episodes']} episode(s)): "
            f"{_fmt(env['arrays_frames_per_s'])} agent frames/s on the numpy path the training "
            f"loop uses ({_fmt(env['arrays_frames_per_s'] * env['ticks_per_step'])} physics "
            f"ticks/s), {_fmt(env['torchrl_frames_per_s'])} frames/s through TorchRL's "
            "`env.rollout` (TensorDicts).",
            "",
        ]
        up = td3["update"]
        lines += [
            f"Gradient updates (batch {up['batch_size']} per seed, {up['agents_per_seed']} "
            f"agents per seed, hidden {up['hidden']}, actor every {up['policy_delay']} "
            "updates, drawing every seed's mini-batch included). One agent group of K seeds "
            "(K x 3 agents, one update for all) against K separate processes (K x the one-seed "
            "update: what one process per seed spends) and against plain batched PyTorch of "
            "the same size (`PlainBatchedTD3`, K x 3 agents). Target: per seed-update "
            f"overhead over plain PyTorch <= {SEED_GROUP_OVERHEAD_TARGET:g}x at K = 5.",
            "",
        ]
        rows = [
            [
                str(g["threads"]),
                str(g["seeds"]),
                f"{g['ms_per_update']:.2f}",
                f"{g['ms_per_seed_update']:.2f}",
                f"{g['separate_processes_ms']:.2f}",
                f"{g['separate_processes_ms'] / g['ms_per_update']:.2f}",
                f"{g['plain_ms']:.2f}",
                f"{g['plain_ms_per_seed']:.2f}",
                f"{g['overhead_over_plain']:.2f}",
            ]
            for g in up["seed_groups"]
        ]
        lines += markdown_table(
            [
                "torch threads",
                "seeds K",
                "group ms/update",
                "ms per seed-update",
                "K separate, ms",
                "speed-up over separate",
                "plain ms/update",
                "plain ms per seed",
                "overhead over plain",
            ],
            rows,
        ).splitlines()
        others = [r for r in up["results"] if r["variant"].endswith("multiagent_mlp")]
        for r in others:
            lines += [
                "",
                f"One seed with TorchRL's `MultiAgentMLP` ({r['threads']} thread(s)): "
                f"{r['ms_per_update']:.2f} ms/update.",
            ]
    return lines


def _last_training_lines(runs: list[Mapping[str, Any]]) -> list[str]:
    """The last ``make train``'s seeds (``training_summary.json``); none without."""
    lines: list[str] = []
    if runs:
        lines += [
            "",
            "Last `make train` (`training_summary.json`; the times are the group's, all its "
            "seeds in one process; CPU = process CPU time / wall time of the training loop, "
            "200 % = both cores, OpenMP threads waiting for work included):",
            "",
        ]
        rows = [
            [
                str(r.get("seed")),
                ", ".join(str(s) for s in r.get("group") or []) or "-",
                str(r.get("episodes")),
                str(r.get("agent_steps")),
                _fmt(r.get("env_ms_per_agent_step"), 2),
                _fmt(r.get("ms_per_update"), 2),
                _fmt(r.get("ms_per_seed_update"), 2),
                _fmt(r.get("wall_time_s"), 1),
                _percent(r.get("cpu_utilisation")),
            ]
            for r in runs
        ]
        lines += markdown_table(
            [
                "seed",
                "group",
                "episodes",
                "agent steps",
                "env ms/step (group)",
                "ms/update (group)",
                "ms per seed-update",
                "wall s",
                "CPU",
            ],
            rows,
        ).splitlines()
    return lines


def _stage_lines(stages: Mapping[str, Any]) -> list[str]:
    """The stages' wall times: the last ``make reproduce``'s and each ``timing.json``."""
    lines = ["", "## Stage wall times", ""]
    if stages["reproduce"]:
        lines += ["Last `make reproduce` (`artifacts/.stamps`, whole stage process):", ""]
        rows = [[k, f"{v:.1f}"] for k, v in stages["reproduce"].items()]
        rows.append(["total", f"{sum(stages['reproduce'].values()):.1f}"])
        lines += markdown_table(["stage", "wall s"], rows).splitlines() + [""]
    else:
        lines += ["No `make reproduce` record (`artifacts/.stamps/*.json`) yet.", ""]
    if stages["timing_json"]:
        lines += ["Each stage's `run(cfg)` (`timing.json`, last run):", ""]
        rows = [[t["stage"], t["file"], f"{t['wall_time_s']:.1f}"] for t in stages["timing_json"]]
        lines += markdown_table(["stage", "file", "wall s"], rows, left=2).splitlines()
    return lines


def _floor_lines(rows: list[Mapping[str, Any]]) -> list[str]:
    """Every stage of the last ``make reproduce`` beside its floor
    (:func:`sts_repro.bench.floors.stage_floors`), the ratio and its verdict."""
    lines = ["", "## Stages against their floors", ""]
    if not rows:
        return lines + ["No `make reproduce` record (`artifacts/reproduce_timing.json`) yet."]
    lines += [
        "A stage's whole process in the last `make reproduce` (or, skipped there, the run "
        "that made its outputs) against its floor. Training: the plain-PyTorch update plus "
        "the run's env stepping (the training-target table's floor). Evaluate, sweep, "
        "uncertainty: every rollout file in the stage's outputs at its controller's "
        "closed-loop speed above, over the cores the stage runs on. Target: time / floor <= "
        f"{STAGE_FLOOR_TARGET:g}, the uncertainty study <= {STUDY_FLOOR_TARGET:g}.",
        "",
    ]
    table = [
        [
            r["stage"],
            _fmt(r["wall_time_s"], 1),
            r["time_source"],
            _fmt(r["floor_s"], 1),
            "-" if r.get("rollouts") is None else f"{r['rollouts']} ({r['simulated_s']:,.0f} s)",
            "-" if r.get("cores") is None else str(r["cores"]),
            "-" if r["floor_ratio"] is None else f"{r['floor_ratio']:.2f}",
            "-" if r["target"] is None else f"{r['target']:g}",
            _verdict(r["meets_target"]),
        ]
        for r in rows
    ]
    header = ["stage", "wall s", "time of", "floor s", "rollouts (simulated)", "cores"]
    lines += markdown_table([*header, "/ floor", "target", "met"], table, left=3).splitlines()
    stand_ins = {k: v for r in rows for k, v in (r.get("stand_ins") or {}).items()}
    if stand_ins:
        named = ", ".join(f"`{k}` at `{v}`'s" for k, v in sorted(stand_ins.items()))
        lines += [
            "",
            f"Controllers the closed-loop benchmark does not run, at a stand-in's speed: {named}.",
        ]
    return lines


def render_markdown(result: Mapping[str, Any]) -> str:
    """``BENCH.md`` from a :func:`sts_repro.bench.run` result (``bench.json``)."""
    lines = _header_lines(result)
    lines += _raw_lines(result)
    lines += _closed_loop_lines(result)
    lines += _tick_time_lines(result)
    lines += _controller_cost_lines(result)
    lines += _td3_lines(result)
    lines += _co_load_lines(result.get("co_load"))
    lines += _last_training_lines(result.get("td3_last_training") or [])
    lines += _training_target_lines(result.get("td3_training_targets") or [])
    lines += _stage_lines(result["stages"])
    lines += _floor_lines(result.get("stage_floors") or [])
    lines += ["", f"Benchmark wall time: {result['bench_wall_time_s']:.0f} s.", ""]
    return "\n".join(lines)
