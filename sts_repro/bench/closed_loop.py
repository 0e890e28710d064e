"""Closed-loop rates, where a tick's time goes, and what each controller costs per call.

Closed loop: one episode of the reference through
:func:`sts_repro.evaluation.rollout.simulate` (the code path of evaluation, sweep and RL
environment), physics steps per second, each repeat's rate divided by the raw rate
measured just before it (:mod:`sts_repro.bench.raw`). To say where a tick's time goes,
the same trajectory is run twice more with the controller's recorded torques replayed
(MuJoCo is deterministic, so the replay is the same trajectory, checked bit for bit):
once as a bare Python loop of ``mj_step`` (the physics along that trajectory, with the
loop's own cost of a Python call per step), once through ``simulate`` with a replaying
controller (:class:`~sts_repro.controllers.replay.Replay`, compiled like the others:
physics + closed loop, one call for the episode).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch

from sts_repro.bench.raw import HeldPosture, raw_step_rate
from sts_repro.bench.settings import CLOCKS, BenchError, BenchSettings
from sts_repro.controllers import build_controller
from sts_repro.controllers.replay import Replay
from sts_repro.controllers.schedule import gain_scale_from_action
from sts_repro.controllers.smc import SMC
from sts_repro.evaluation.rollout import GainScheduler, Rollout, simulate
from sts_repro.reference.trajectory import Reference
from sts_repro.rl.agents import make_actor
from sts_repro.rl.env import ACTION_DIM, N_AGENTS, OBS_DIM, OBSERVATION_NAMES
from sts_repro.rl.policy import GainSchedulePolicy, TD3GainScheduler, load_gain_scheduler
from sts_repro.task import SitToStand, SitToStandPhysics, make_environment

NON_LEARNING_TARGET = 0.85
"""Closed-loop rate / raw C rate every non-learning controller should reach but SMC."""
MODEL_BASED_TARGET = 0.75
"""The same for SMC (its model's ``M(q)`` and bias forces every tick) and the proposed
controller (RBF-MFAC + TD3 actor, Python once per agent step)."""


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
    # Every actuator's force per tick: the exoskeleton's six, then the human's servos.
    torque = np.column_stack(
        [rollout.torque.reshape(len(rollout.t), 6), rollout.trunk_torque, rollout.arm_torque]
    )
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
            ran = reference.head(float(rollout.t[-1] - rollout.t[0]))
            replay_rate, replayed = timed_simulate(
                physics, Replay(rollout.torque), ran, None, 1e9, control_timestep_s, clock
            )
            case.replay_rates.append(replay_rate)
            physics_rate, exact = physics_replay_rate(physics, rollout, clock)
            case.physics_rates.append(physics_rate)
            case.replay_exact &= exact and bool(np.array_equal(replayed.qpos, rollout.qpos))
    return raw


# -- per-call costs ------------------------------------------------------------------------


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


# -- the cases -----------------------------------------------------------------------------


def proposed_case(
    cfg: Mapping, physics: SitToStandPhysics, train_cfg: Mapping | None, seed: int
) -> ControllerCase:
    """RBF-MFAC + TD3 actor at 50 Hz: the trained ``policy.pt`` of ``seed`` when it exists,
    else an untrained actor of the configured shape (its actions are arbitrary; its cost is
    the trained one's)."""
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


def controller_cases(
    cfg: Mapping,
    physics: SitToStandPhysics,
    train_cfg: Mapping | None,
    settings: BenchSettings,
) -> list[ControllerCase]:
    """The configured ``controllers`` (or the ``bench.only`` subset), the proposed last."""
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
    return cases


def closed_loop_section(
    physics: SitToStandPhysics,
    reference: Reference,
    cases: list[ControllerCase],
    posture: HeldPosture,
    settings: BenchSettings,
    error_bound_rad: float,
    control_timestep_s: float,
) -> dict[str, Any]:
    """Run :func:`closed_loop_benchmark` and the per-call costs; ``bench.json``'s
    ``closed_loop``: the raw rates beside the loops and one row per case."""
    clock = CLOCKS[settings.clock]
    raw = closed_loop_benchmark(
        physics, reference, cases, posture, settings, error_bound_rad, control_timestep_s
    )
    rows = []
    for case in cases:
        rate = _median(case.rates)
        tick_us, replay_us, physics_us = (
            1e6 / rate,
            1e6 / _median(case.replay_rates),
            1e6 / _median(case.physics_rates),
        )
        controller = case.build()
        model_based = case.learning or isinstance(controller, SMC)
        target = MODEL_BASED_TARGET if model_based else NON_LEARNING_TARGET
        row = {
            "controller": case.name,
            "note": case.note,
            "steps_per_s": rate,
            "best_steps_per_s": max(case.rates),
            "ratio_to_raw_c": _median(case.ratio_c),
            "ratio_to_raw_python": _median(case.ratio_py),
            # Best against best: each rate's least-disturbed repeat.
            "best_ratio_to_raw_c": max(case.rates) / max(raw["c_loop"]),
            "best_ratio_to_raw_python": max(case.rates) / max(raw["python_loop"]),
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
            task = SitToStand(reference, controller, None, error_bound_rad, record=False)
            obs = make_environment(physics, task, control_timestep_s).reset().observation
            costs = scheduler_call_us(
                case.scheduler, controller, obs, settings.scheduler_calls, clock
            )
            ticks_per_step = round(control_timestep_s / physics.timestep())
            row.update(costs)
            row["scheduler_per_tick_us"] = (
                costs["actor_us"] + costs["gain_update_us"]
            ) / ticks_per_step
        rows.append(row)
    return {
        "raw_python_loop_steps_per_s": _median(raw["python_loop"]),
        "raw_c_loop_steps_per_s": _median(raw["c_loop"]),
        "best_raw_python_loop_steps_per_s": max(raw["python_loop"]),
        "best_raw_c_loop_steps_per_s": max(raw["c_loop"]),
        "episode_s": float(reference.duration_s),
        "rows": rows,
    }
