"""`make bench`: the closed loop's speed against raw MuJoCo, what each controller costs per
1 kHz tick, TD3 training throughput, and the wall time of every stage.

This is a benchmark, not a test: its figures depend on the machine and on whatever else
runs on it. To keep them comparable within one run, every measurement is repeated
``repeats`` times in interleaved order (raw physics, then every controller, then again;
a first, discarded round warms up), each figure is the median over the repeats, and each
ratio is taken within a repeat
(closed loop over the raw rate measured just before it) before its median is taken, so
load from other processes hits numerator and denominator alike. Times are this process's
CPU time by default (``bench.clock=process``; ``wall`` for elapsed time), which on a
shared machine measures what the code costs rather than how long it waited for a core.

Reference rates ("raw"): ``mujoco.mj_step`` on the plant with constant controls, from a
posture held by a stiff PD for ``settle_s`` and then left to the frozen torques, restarted
every ``chunk_steps`` so that the posture does not drift away from the one measured.
``seated`` is where every episode starts and spends its first seconds, with the seat
contact active; ``standing`` has no contact. Two loops are timed: a Python loop of single
``mj_step(m, d)`` calls, and ``mj_step(m, d, nstep)`` in C. The C loop is the physical
limit; the Python loop is the best any per-tick Python controller can reach, since the
closed loop must return to Python every tick. Ratios are given against both.

Closed loop: one episode of the reference through
:func:`sts_repro.evaluation.rollout.simulate` (the code path of evaluation, sweep and RL
environment), physics steps per second. To say where a tick's time goes, the same
trajectory is run twice more with the controller's recorded torques replayed
(MuJoCo is deterministic, so the replay is the same trajectory, checked bit for bit):
once as a bare Python loop of ``mj_step`` (the physics along that trajectory), once through
``simulate`` with a replaying controller (physics + closed loop + dm-control env).
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sts_repro.artifacts import write_json, write_text
from sts_repro.controllers import build_controller
from sts_repro.evaluation.rollout import GainScheduler, Rollout, simulate
from sts_repro.provenance import package_versions
from sts_repro.reference.trajectory import Reference
from sts_repro.task import SitToStandPhysics

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

NON_LEARNING_TARGET = 0.5
"""Closed-loop rate / raw rate every non-learning controller should reach (issue 6)."""
PROPOSED_TARGET = 0.25
"""The same for the proposed controller (RBF-MFAC + TD3 actor)."""


CLOCKS: dict[str, Callable[[], float]] = {
    "process": time.process_time,
    "wall": time.perf_counter,
}
"""The timers a benchmark can use (``bench.clock``)."""


class BenchError(ValueError):
    """A benchmark setting or input is invalid (one line)."""


@dataclass(frozen=True)
class BenchSettings:
    """The ``bench`` config node.

    Attributes
    ----------
    repeats : interleaved repetitions of every throughput measurement (median reported).
    raw_steps : physics steps per raw measurement, in chunks of ``chunk_steps`` that each
        restart from the held posture.
    settle_s : how long the PD settles a posture before its torques are frozen, s.
    tick_calls : controller calls per per-tick cost measurement.
    scheduler_calls : gain-scheduler (actor) calls per measurement.
    policy_seed : the trained seed whose ``policy.pt`` the proposed controller uses when it
        exists; otherwise a freshly initialised actor of the same shape.
    td3 : run the TD3 training benchmarks.
    td3_updates : gradient updates per variant and thread count in the update benchmark.
    td3_threads : torch thread counts of the update benchmark.
    env_episodes : episodes of the TD3 environment benchmark.
    clock : ``process`` (CPU time of this process: what the code costs, whatever else
        the shared machine runs) or ``wall`` (elapsed time).
    """

    repeats: int = 5
    raw_steps: int = 10_000
    chunk_steps: int = 1_000
    settle_s: float = 1.0
    tick_calls: int = 5_000
    scheduler_calls: int = 2_000
    policy_seed: int = 0
    td3: bool = True
    td3_updates: int = 300
    td3_threads: tuple[int, ...] = (1,)
    env_episodes: int = 1
    clock: str = "process"

    @classmethod
    def from_config(cls, node: Mapping[str, Any]) -> BenchSettings:
        known = set(cls.__dataclass_fields__) | {"reference_path", "only"}
        unknown = sorted(set(node) - known)
        if unknown:
            raise BenchError(
                f"bench.{unknown[0]}: unknown key; expected {', '.join(sorted(known))}"
            )
        values = {k: node[k] for k in cls.__dataclass_fields__ if k in node}
        if "td3_threads" in values:
            values["td3_threads"] = tuple(int(t) for t in values["td3_threads"])
        settings = cls(**values)
        for key in ("repeats", "raw_steps", "chunk_steps", "tick_calls", "scheduler_calls"):
            if not int(getattr(settings, key)) >= 1:
                raise BenchError(f"bench.{key}={getattr(settings, key)} must be >= 1")
        if settings.clock not in CLOCKS:
            raise BenchError(f"bench.clock={settings.clock!r}: expected one of {', '.join(CLOCKS)}")
        if settings.raw_steps % settings.chunk_steps:
            raise BenchError(
                f"bench.raw_steps={settings.raw_steps} must be a multiple of "
                f"bench.chunk_steps={settings.chunk_steps}"
            )
        return settings


# -- raw physics ---------------------------------------------------------------------------


@dataclass(frozen=True)
class HeldPosture:
    """A settled state and the constant torques that hold it (the raw benchmark's start)."""

    keyframe: str
    state: np.ndarray
    ctrl: np.ndarray
    contacts: int


def held_posture(
    physics: SitToStandPhysics, keyframe: str, settle_s: float = 1.0, kp: float = 3000.0
) -> HeldPosture:
    """Settle ``keyframe`` under a stiff joint PD for ``settle_s`` and freeze its torques.

    The PD (``kp`` Nm/rad, ``kp/10`` Nm s/rad) pushes the thighs onto the seat when seated;
    the torques it applies at the end hold the posture (they balance gravity and contact)
    and are what the raw benchmark applies as constant controls.
    """
    m, d = physics.model.ptr, physics.data.ptr
    physics.reset_to_keyframe(keyframe)
    target = physics.joint_angles().copy()
    ctrl = d.ctrl.reshape(2, 3)
    for _ in range(round(settle_s / physics.timestep())):
        mujoco.mj_step1(m, d)
        ctrl[...] = kp * (target - physics.joint_angles()) - 0.1 * kp * physics.joint_velocities()
        mujoco.mj_step2(m, d)
    state = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, state, _STATE)
    return HeldPosture(keyframe, state, d.actuator_force.copy(), int(d.ncon))


def raw_step_rate(
    physics: SitToStandPhysics,
    posture: HeldPosture,
    n_steps: int,
    chunk: int,
    python_loop: bool,
    clock: Callable[[], float] = time.process_time,
) -> tuple[float, float]:
    """Steps per second of ``mj_step`` with ``posture.ctrl`` held constant, and the mean
    number of contacts at the end of each chunk.

    ``python_loop``: one ``mj_step(m, d)`` call per step from Python; otherwise
    ``mj_step(m, d, chunk)`` runs the chunk in C.
    """
    m, d = physics.model.ptr, physics.data.ptr
    step = mujoco.mj_step
    elapsed, contacts = 0.0, []
    for _ in range(n_steps // chunk):
        mujoco.mj_setState(m, d, posture.state, _STATE)
        d.ctrl[:] = posture.ctrl
        d.qacc_warmstart[:] = 0.0
        if python_loop:
            t0 = clock()
            for _ in range(chunk):
                step(m, d)
            elapsed += clock() - t0
        else:
            t0 = clock()
            step(m, d, chunk)
            elapsed += clock() - t0
        contacts.append(d.ncon)
    return n_steps / elapsed, float(np.mean(contacts))


# -- closed loop ---------------------------------------------------------------------------


class ReplayController:
    """Returns the torques a rollout recorded, tick by tick (a controller that costs
    almost nothing and reproduces that rollout's trajectory exactly)."""

    name = "replay"

    def __init__(self, torque: np.ndarray) -> None:
        self._torque = np.asarray(torque, dtype=float)
        self._k = 0

    def reset(self) -> None:
        self._k = 0

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        self._k += 1
        return self._torque[self._k]


def timed_simulate(
    physics: SitToStandPhysics,
    controller: Any,
    reference: Reference,
    scheduler: GainScheduler | None = None,
    error_bound_rad: float = np.deg2rad(30.0),
    control_timestep_s: float = 0.02,
    clock: Callable[[], float] = time.process_time,
) -> tuple[float, Rollout]:
    """Physics steps per second of one :func:`simulate` episode, and its rollout."""
    t0 = clock()
    rollout = simulate(
        physics,
        controller,
        reference,
        scheduler=scheduler,
        error_bound_rad=error_bound_rad,
        control_timestep_s=control_timestep_s,
    )
    elapsed = clock() - t0
    return (len(rollout.t) - 1) / elapsed, rollout


def physics_replay_rate(
    physics: SitToStandPhysics, rollout: Rollout, clock: Callable[[], float] = time.process_time
) -> tuple[float, bool]:
    """Steps per second of a bare Python ``mj_step`` loop that replays ``rollout``'s torques
    from the seated keyframe, and whether it reproduced the rollout's ``qpos`` exactly."""
    m, d = physics.model.ptr, physics.data.ptr
    torque = rollout.torque.reshape(len(rollout.t), 6)
    physics.reset_to_keyframe("seated")
    ctrl, step = d.ctrl, mujoco.mj_step
    t0 = clock()
    for k in range(1, len(torque)):
        ctrl[:] = torque[k]
        step(m, d)
    elapsed = clock() - t0
    same = bool(np.array_equal(d.qpos, rollout.qpos[-1]))
    return (len(torque) - 1) / elapsed, same


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


@dataclass
class ControllerCase:
    """One row of the closed-loop table: a controller, and a scheduler for the proposed."""

    name: str
    build: Callable[[], Any]
    scheduler: GainScheduler | None = None
    learning: bool = False
    note: str = ""
    rates: list[float] = field(default_factory=list)
    replay_rates: list[float] = field(default_factory=list)
    physics_rates: list[float] = field(default_factory=list)
    ratio_c: list[float] = field(default_factory=list)
    ratio_py: list[float] = field(default_factory=list)
    replay_exact: bool = True
    diverged: bool = False
    ticks: int = 0
    rollout: Rollout | None = None


def closed_loop_benchmark(
    physics: SitToStandPhysics,
    reference: Reference,
    cases: list[ControllerCase],
    posture: HeldPosture,
    settings: BenchSettings,
    error_bound_rad: float,
    control_timestep_s: float,
) -> dict[str, list[float]]:
    """Interleaved repeats of the raw rates (seated posture) and every case's closed loop,
    physics replay and loop replay; fills the cases and returns the raw rates."""
    clock = CLOCKS[settings.clock]
    raw: dict[str, list[float]] = {"python_loop": [], "c_loop": []}
    for repeat in range(-1, settings.repeats):  # repeat -1 warms up and is discarded
        py, _ = raw_step_rate(
            physics, posture, settings.raw_steps, settings.chunk_steps, True, clock
        )
        c, _ = raw_step_rate(
            physics, posture, settings.raw_steps, settings.chunk_steps, False, clock
        )
        if repeat >= 0:
            raw["python_loop"].append(py)
            raw["c_loop"].append(c)
        for case in cases:
            rate, rollout = timed_simulate(
                physics,
                case.build(),
                reference,
                case.scheduler,
                error_bound_rad,
                control_timestep_s,
                clock,
            )
            case.diverged, case.ticks = rollout.diverged, len(rollout.t) - 1
            case.rollout = rollout
            if repeat < 0:
                continue
            case.rates.append(rate)
            case.ratio_c.append(rate / c)
            case.ratio_py.append(rate / py)
            # The replays run exactly the ticks the rollout ran (up to its divergence).
            n = len(rollout.t)
            ran = Reference(
                reference.t[:n],
                reference.q[:n],
                reference.qd[:n],
                reference.qdd[:n],
                reference.phase[:n],
            )
            replay_rate, replayed = timed_simulate(
                physics, ReplayController(rollout.torque), ran, None, 1e9, control_timestep_s, clock
            )
            case.replay_rates.append(replay_rate)
            physics_rate, exact = physics_replay_rate(physics, rollout, clock)
            case.physics_rates.append(physics_rate)
            case.replay_exact &= exact and bool(np.array_equal(replayed.qpos, rollout.qpos))
    return raw


# -- per-tick costs ------------------------------------------------------------------------


def _seconds_per_call(
    fn: Callable[[int], Any], calls: int, clock: Callable[[], float] = time.process_time
) -> float:
    t0 = clock()
    for k in range(calls):
        fn(k)
    return (clock() - t0) / calls


def controller_tick_us(
    controller: Any,
    physics: SitToStandPhysics,
    rollout: Rollout,
    reference: Reference,
    calls: int,
    clock: Callable[[], float] = time.process_time,
) -> float:
    """Microseconds per ``controller.torque`` call on states of ``rollout``.

    The states cycle through the rollout (angles as recorded, velocities by finite
    differences); model-based controllers see the physics after one ``mj_step1`` at the
    seated keyframe (their cost does not depend on where the model is evaluated). The
    harness's own loop (indexing, the call) is measured with a constant controller and
    subtracted. Best of three.
    """
    physics.reset_to_keyframe("seated")
    mujoco.mj_step1(physics.model.ptr, physics.data.ptr)
    n = len(rollout.t)
    q = np.ascontiguousarray(rollout.q)
    qd = np.gradient(q, rollout.t, axis=0) if n > 1 else np.zeros_like(q)
    t, q_ref, qd_ref, qdd_ref = reference.t, reference.q, reference.qd, reference.qdd
    zero = np.zeros((2, 3))
    controller.reset()

    def constant(time_s, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        return zero

    def caller(fn: Callable[..., Any]) -> Callable[[int], Any]:
        def call(k: int) -> Any:
            i = k % n
            return fn(t[i], q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i])

        return call

    best = min(_seconds_per_call(caller(controller.torque), calls, clock) for _ in range(3))
    harness = min(_seconds_per_call(caller(constant), calls, clock) for _ in range(3))
    controller.reset()
    return 1e6 * max(best - harness, 0.0)


def scheduler_call_us(
    scheduler: GainScheduler,
    controller: Any,
    observation: Mapping,
    calls: int,
    clock: Callable[[], float] = time.process_time,
) -> dict[str, float]:
    """Microseconds per gain-scheduler call (observation -> actor -> action) and per gain
    update of the controller (``gain_scale_from_action`` + ``set_gain_scale``), both once
    per agent step. The gain update alternates between two actions, as a policy's do."""
    from sts_repro.controllers.schedule import gain_scale_from_action

    action = np.asarray(scheduler(observation, controller))
    actions = (action, np.clip(-action + 0.1, -1.0, 1.0))

    def act(k: int) -> Any:
        return scheduler(observation, controller)

    def update(k: int) -> None:
        controller.set_gain_scale(gain_scale_from_action(actions[k % 2]))

    actor_s = min(_seconds_per_call(act, calls, clock) for _ in range(3))
    update_s = min(_seconds_per_call(update, calls, clock) for _ in range(3))
    controller.reset()
    return {"actor_us": 1e6 * actor_s, "gain_update_us": 1e6 * update_s}


# -- the proposed controller ---------------------------------------------------------------


def proposed_case(
    cfg: Mapping, physics: SitToStandPhysics, train_cfg: Mapping | None, seed: int
) -> ControllerCase:
    """RBF-MFAC + TD3 actor at 50 Hz: the trained ``policy.pt`` of ``seed`` when it exists,
    else an untrained actor of the configured shape (its actions are arbitrary; its cost is
    the trained one's)."""
    import torch

    from sts_repro.rl.agents import make_actor
    from sts_repro.rl.env import ACTION_DIM, N_AGENTS, OBS_DIM, OBSERVATION_NAMES
    from sts_repro.rl.policy import GainSchedulePolicy, TD3GainScheduler, load_gain_scheduler

    controller_cfg = cfg["controllers"]["proposed"]
    scheduler_cfg = controller_cfg["scheduler"]
    path = Path(str(scheduler_cfg["policy_path"]).format(seed=seed))
    if path.exists():
        scheduler = load_gain_scheduler(scheduler_cfg, seed, controller_cfg)
        note = f"trained policy {path}"
    else:
        if train_cfg is None:
            raise BenchError(f"{path}: no trained policy and no train config for a fresh actor")
        td3, env = train_cfg["td3"], train_cfg["env"]
        torch.manual_seed(seed)
        meta = {
            "actor_hidden": [int(h) for h in td3["actor_hidden"]],
            "activation": str(td3["activation"]),
            "network": str(td3["network"]),
        }
        actor = make_actor(
            N_AGENTS, OBS_DIM, ACTION_DIM, meta["actor_hidden"], meta["activation"], meta["network"]
        )
        policy = GainSchedulePolicy.from_state_dict(actor.state_dict(), meta)
        obs_scale = np.array([float(env["obs_scale"][n]) for n in OBSERVATION_NAMES])
        scheduler = TD3GainScheduler(policy, obs_scale, name="td3_untrained")
        note = (
            f"untrained actor {N_AGENTS}x{OBS_DIM}-"
            + "-".join(str(h) for h in meta["actor_hidden"])
            + f"-{ACTION_DIM} (no {path})"
        )
    return ControllerCase(
        "proposed",
        lambda: build_controller(controller_cfg, physics),
        scheduler=scheduler,
        learning=True,
        note=note,
    )


# -- TD3 training --------------------------------------------------------------------------


def td3_benchmark(train_cfg: Mapping, settings: BenchSettings) -> dict[str, Any]:
    """Environment frames per second (both env paths) and gradient updates per second
    (TorchRL ``TD3Loss`` variants beside plain batched PyTorch), from the TD3 pieces."""
    from sts_repro.rl import training
    from sts_repro.rl.env import bench_env, make_gain_env

    out: dict[str, Any] = {}
    env = make_gain_env(train_cfg)
    out["env"] = bench_env(env, episodes=settings.env_episodes)
    update = training.bench_update(
        train_cfg["td3"], threads=settings.td3_threads, n_updates=settings.td3_updates
    )
    for row in update["results"]:
        row["updates_per_s"] = 1e3 / row["ms_per_update"]
    out["update"] = update
    return out


def last_training_runs(training_dir: Path) -> list[dict[str, Any]]:
    """``training_summary.json`` of every seed of the last ``make train``."""
    runs = []
    for path in sorted(training_dir.glob("seed_*/training_summary.json")):
        try:
            summary = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            continue
        if isinstance(summary, dict):
            summary["file"] = str(path)
            runs.append(summary)
    return runs


# -- stage wall times ----------------------------------------------------------------------


def stage_wall_times(artifacts_dir: Path) -> dict[str, Any]:
    """Wall time per stage of the last ``make reproduce`` (``.stamps``: the whole stage
    process, imports and Hydra included) and each stage's own ``timing.json`` (its
    ``run(cfg)``)."""
    from sts_repro.report.stage import read_stamps

    stamps = read_stamps(artifacts_dir)
    timings = []
    for path in sorted(artifacts_dir.rglob("timing.json")):
        if "bench" in path.relative_to(artifacts_dir).parts:
            continue
        try:
            record = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            continue
        if isinstance(record, dict) and isinstance(record.get("wall_time_s"), int | float):
            timings.append(
                {
                    "file": str(path.relative_to(artifacts_dir)),
                    "stage": str(record.get("stage", "")),
                    "wall_time_s": float(record["wall_time_s"]),
                }
            )
    return {"reproduce": stamps, "timing_json": timings}


# -- the stage -----------------------------------------------------------------------------


def _load_reference(cfg: Mapping) -> Reference:
    from sts_repro.evaluation.stage import load_stage_reference

    return load_stage_reference(cfg)


def machine_info() -> dict[str, Any]:
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
    }
    info.update(package_versions(("mujoco", "numba", "numpy", "torch", "torchrl")))
    try:
        info["load_average_1min"] = os.getloadavg()[0]
    except OSError:
        pass
    return info


def run(cfg: Mapping, train_cfg: Mapping | None = None) -> dict[str, Any]:
    """Run every benchmark, write ``bench.json`` and ``BENCH.md`` to ``paths.bench_dir``.

    Parameters
    ----------
    cfg : the composed ``bench`` config (``plant``, ``paths``, ``controllers``,
        ``evaluation``, ``bench``).
    train_cfg : the composed ``train`` config (TD3 and env settings) for the TD3
        benchmarks and an untrained actor; ``None`` skips what needs it.
    """
    settings = BenchSettings.from_config(cfg["bench"])
    out_dir = Path(str(cfg["paths"]["bench_dir"]))
    artifacts_dir = Path(str(cfg["paths"]["artifacts_dir"]))
    reference = _load_reference(cfg)
    evaluation = cfg["evaluation"]
    error_bound = np.deg2rad(float(evaluation["error_bound_deg"]))
    step_s = float(evaluation["control_timestep_s"])
    physics = SitToStandPhysics.from_config(cfg["plant"])
    clock = CLOCKS[settings.clock]
    result: dict[str, Any] = {"machine": machine_info(), "settings": settings.__dict__.copy()}
    result["settings"]["td3_threads"] = list(settings.td3_threads)
    started = time.perf_counter()

    # Raw physics at both postures (the seated one is measured again beside every closed
    # loop below; these standalone figures add the contact-free posture).
    postures = {k: held_posture(physics, k, settings.settle_s) for k in ("seated", "standing")}
    raw_table = {}
    for key, posture in postures.items():
        rows: dict[str, list[float]] = {"python_loop": [], "c_loop": [], "contacts": []}
        raw_step_rate(physics, posture, settings.chunk_steps, settings.chunk_steps, True, clock)
        for _ in range(settings.repeats):
            for loop, python in (("python_loop", True), ("c_loop", False)):
                rate, contacts = raw_step_rate(
                    physics, posture, settings.raw_steps, settings.chunk_steps, python, clock
                )
                rows[loop].append(rate)
                rows["contacts"].append(contacts)
        raw_table[key] = {
            "python_loop_steps_per_s": _median(rows["python_loop"]),
            "c_loop_steps_per_s": _median(rows["c_loop"]),
            "mean_contacts": float(np.mean(rows["contacts"])),
            "seat_contact": posture.contacts > 0,
        }
    result["raw"] = raw_table

    # Closed loop, every controller, interleaved with the raw seated rate.
    controllers = dict(cfg["controllers"])
    only = cfg["bench"].get("only")
    if only:
        unknown = sorted(set(only) - set(controllers))
        if unknown:
            raise BenchError(f"bench.only: unknown controller(s) {', '.join(unknown)}")
        controllers = {k: v for k, v in controllers.items() if k in only}
    cases = [
        ControllerCase(name, lambda c=node: build_controller(c, physics))
        for name, node in controllers.items()
        if name != "proposed"
    ]
    if "proposed" in controllers:
        cases.append(proposed_case(cfg, physics, train_cfg, settings.policy_seed))
    raw_cl = closed_loop_benchmark(
        physics, reference, cases, postures["seated"], settings, error_bound, step_s
    )
    raw_py, raw_c = _median(raw_cl["python_loop"]), _median(raw_cl["c_loop"])
    closed = []
    for case in cases:
        rate = _median(case.rates)
        target = PROPOSED_TARGET if case.learning else NON_LEARNING_TARGET
        tick_us, replay_us, physics_us = (
            1e6 / rate,
            1e6 / _median(case.replay_rates),
            1e6 / _median(case.physics_rates),
        )
        controller = case.build()
        row = {
            "controller": case.name,
            "note": case.note,
            "steps_per_s": rate,
            "best_steps_per_s": max(case.rates),
            "ratio_to_raw_c": _median(case.ratio_c),
            "ratio_to_raw_python": _median(case.ratio_py),
            # Best against best: each rate's least-disturbed repeat.
            "best_ratio_to_raw_c": max(case.rates) / max(raw_cl["c_loop"]),
            "best_ratio_to_raw_python": max(case.rates) / max(raw_cl["python_loop"]),
            "target": target,
            "meets_target_c": _median(case.ratio_c) >= target,
            "meets_target_python": _median(case.ratio_py) >= target,
            "tick_us": tick_us,
            "physics_us": physics_us,
            "loop_env_us": replay_us - physics_us,
            "controller_in_loop_us": tick_us - replay_us,
            "replay_exact": case.replay_exact,
            "ticks": case.ticks,
            "diverged": case.diverged,
        }
        row["controller_call_us"] = controller_tick_us(
            controller, physics, case.rollout, reference, settings.tick_calls, clock
        )
        if case.scheduler is not None:
            from sts_repro.task import SitToStand, make_environment

            task = SitToStand(reference, controller, None, error_bound, record=False)
            obs = make_environment(physics, task, step_s).reset().observation
            costs = scheduler_call_us(
                case.scheduler, controller, obs, settings.scheduler_calls, clock
            )
            ticks_per_step = round(step_s / physics.timestep())
            row.update(costs)
            row["scheduler_per_tick_us"] = (
                costs["actor_us"] + costs["gain_update_us"]
            ) / ticks_per_step
        closed.append(row)
    result["closed_loop"] = {
        "raw_python_loop_steps_per_s": raw_py,
        "raw_c_loop_steps_per_s": raw_c,
        "best_raw_python_loop_steps_per_s": max(raw_cl["python_loop"]),
        "best_raw_c_loop_steps_per_s": max(raw_cl["c_loop"]),
        "episode_s": float(reference.duration_s),
        "rows": closed,
    }

    if settings.td3 and train_cfg is not None:
        result["td3"] = td3_benchmark(train_cfg, settings)
    result["td3_last_training"] = last_training_runs(Path(str(cfg["paths"]["training_dir"])))
    result["stages"] = stage_wall_times(artifacts_dir)
    result["bench_wall_time_s"] = time.perf_counter() - started

    markdown = render_markdown(result)
    write_json(out_dir / "bench.json", result)
    write_text(out_dir / "BENCH.md", markdown)
    print(markdown)
    return result


# -- BENCH.md ------------------------------------------------------------------------------


def _fmt(x: float | None, digits: int = 0) -> str:
    if x is None:
        return "-"
    return f"{x:,.{digits}f}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def render_markdown(result: Mapping[str, Any]) -> str:
    """``BENCH.md`` from a :func:`run` result."""
    m = result["machine"]
    s = result["settings"]
    lines = [
        "# Benchmark",
        "",
        f"{m['date_utc']} UTC; {m['platform']}, {m['cpus']} CPUs; Python {m['python']}, "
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
    lines += _table(
        [
            "posture",
            "seat contact",
            "contacts",
            "Python loop, steps/s",
            "C loop `mj_step(m, d, n)`, steps/s",
            "Python / C",
        ],
        rows,
    )
    cl = result["closed_loop"]
    lines += [
        "",
        f"## Closed loop (one {cl['episode_s']:g} s episode through "
        "`sts_repro.evaluation.rollout.simulate`)",
        "",
        "Raw reference measured beside every closed loop, seated posture: "
        f"C loop {_fmt(cl['raw_c_loop_steps_per_s'])} "
        f"(best {_fmt(cl['best_raw_c_loop_steps_per_s'])}) steps/s, the physical limit; Python "
        f"loop {_fmt(cl['raw_python_loop_steps_per_s'])} "
        f"(best {_fmt(cl['best_raw_python_loop_steps_per_s'])}) steps/s, the ceiling of any "
        "closed loop that returns to Python every tick. Target: non-learning >= "
        f"{NON_LEARNING_TARGET:.0%}, proposed >= {PROPOSED_TARGET:.0%} of raw.",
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
    lines += _table(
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
    )
    lines += [
        "",
        "Median: of the per-repeat ratios (closed loop over the raw rate measured just before "
        "it). Best: the fastest closed-loop repeat over the fastest raw repeat (each one's "
        "least-disturbed run).",
    ]
    notes = [r for r in cl["rows"] if r["note"]]
    for r in notes:
        lines += ["", f"`{r['controller']}` gain scheduler: {r['note']}."]
    lines += [
        "",
        "### Where a tick's time goes (us per 1 kHz tick)",
        "",
        "physics: a bare Python `mj_step` loop replaying the run's torques (the same "
        "trajectory); loop + env: the same replay through `simulate` (ClosedLoop tick, "
        "dm-control `Environment.step` every 20 ticks, recording) minus physics; "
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
    lines += _table(
        ["controller", "tick", "physics", "loop + env", "controller", "replay exact"], rows
    )
    lines += [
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
    lines += _table(
        [
            "controller",
            "torque() us/tick",
            "actor us/call (50 Hz)",
            "gain update us/call",
            "total us/tick (amortised)",
        ],
        rows,
    )
    lines += ["", "## TD3 training", ""]
    td3 = result.get("td3")
    if td3 is None:
        lines.append("Not run (`bench.td3=false` or no train config).")
    else:
        env = td3["env"]
        lines += [
            "Wall-clock, from the TD3 helpers `sts_repro.rl.env.bench_env` and "
            "`sts_repro.rl.training.bench_update`. "
            f"Environment (random actions, {s['env_episodes']} episode(s)): "
            f"{_fmt(env['arrays_frames_per_s'])} agent frames/s on the numpy path the training "
            f"loop uses ({_fmt(env['arrays_frames_per_s'] * env['ticks_per_step'])} physics "
            f"ticks/s), {_fmt(env['torchrl_frames_per_s'])} frames/s through TorchRL's "
            "`env.rollout` (TensorDicts).",
            "",
        ]
        up = td3["update"]
        lines += [
            f"Gradient updates (batch {up['batch_size']}, {up['n_agents']} agents, hidden "
            f"{up['hidden']}, actor every {up['policy_delay']} updates, one mini-batch sample "
            "included):",
            "",
        ]
        rows = [
            [
                str(r["threads"]),
                r["variant"],
                f"{r['ms_per_update']:.2f}",
                f"{r['updates_per_s']:.0f}",
            ]
            for r in up["results"]
        ]
        lines += _table(["torch threads", "update", "ms/update", "updates/s"], rows)
    runs = result.get("td3_last_training") or []
    if runs:
        lines += ["", "Last `make train` (training_summary.json):", ""]
        rows = [
            [
                str(r.get("seed")),
                str(r.get("episodes")),
                str(r.get("agent_steps")),
                _fmt(r.get("env_frames_per_s")),
                _fmt(r.get("ms_per_update"), 2),
                _fmt(r.get("wall_time_s"), 1),
            ]
            for r in runs
        ]
        lines += _table(
            ["seed", "episodes", "agent steps", "env frames/s", "ms/update", "wall s"], rows
        )
    lines += ["", "## Stage wall times", ""]
    stages = result["stages"]
    if stages["reproduce"]:
        lines += ["Last `make reproduce` (`artifacts/.stamps`, whole stage process):", ""]
        rows = [[k, f"{v:.1f}"] for k, v in stages["reproduce"].items()]
        rows.append(["total", f"{sum(stages['reproduce'].values()):.1f}"])
        lines += _table(["stage", "wall s"], rows) + [""]
    else:
        lines += ["No `make reproduce` record (`artifacts/.stamps/*.json`) yet.", ""]
    if stages["timing_json"]:
        lines += ["Each stage's `run(cfg)` (`timing.json`, last run):", ""]
        rows = [[t["stage"], t["file"], f"{t['wall_time_s']:.1f}"] for t in stages["timing_json"]]
        lines += _table(["stage", "file", "wall s"], rows)
    lines += ["", f"Benchmark wall time: {result['bench_wall_time_s']:.0f} s.", ""]
    return "\n".join(lines)


__all__ = [
    "NON_LEARNING_TARGET",
    "PROPOSED_TARGET",
    "BenchError",
    "BenchSettings",
    "HeldPosture",
    "ReplayController",
    "closed_loop_benchmark",
    "controller_tick_us",
    "held_posture",
    "physics_replay_rate",
    "raw_step_rate",
    "render_markdown",
    "run",
    "scheduler_call_us",
    "stage_wall_times",
    "td3_benchmark",
]
