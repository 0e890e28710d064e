"""The evaluation stage: every configured controller over the reference on the plant.

Writes ``metrics.csv`` (Table 4's metrics per controller and joint), one ``.npz`` time
series per run, Table 8 beside the paper's values, Figs. 9-13, and (when enabled) the
rerun recording with an off-screen video per run.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from sts_repro.artifacts import write_csv, write_npz
from sts_repro.controllers import build_controller
from sts_repro.evaluation.metrics import rollout_metrics
from sts_repro.evaluation.rollout import Rollout, simulate
from sts_repro.reference.io import load_reference
from sts_repro.reference.trajectory import Reference
from sts_repro.task import Disturbance, SitToStandPhysics


class EvaluationError(ValueError):
    """A configuration or input problem of the evaluation or sweep stages (one line)."""


def truncate_reference(reference: Reference, duration_s: float | None) -> Reference:
    """The first ``duration_s`` of a reference (all of it for ``None``)."""
    if duration_s is None:
        return reference
    if not 0 < duration_s <= reference.duration_s + 1e-9:
        raise EvaluationError(
            f"evaluation.duration_s={duration_s} must lie in (0, {reference.duration_s}] s"
        )
    n = round(duration_s / reference.dt_s) + 1
    return Reference(
        reference.t[:n], reference.q[:n], reference.qd[:n], reference.qdd[:n], reference.phase[:n]
    )


def load_stage_reference(cfg: DictConfig) -> Reference:
    """The reference artifact named by ``cfg.evaluation.reference_path``, truncated."""
    path = Path(cfg.evaluation.reference_path)
    if not path.exists():
        raise EvaluationError(f"{path}: reference artifact not found (run `make reference`)")
    return truncate_reference(load_reference(path), cfg.evaluation.duration_s)


def selected_controllers(cfg: DictConfig) -> dict[str, DictConfig]:
    """``{name: config}``: the one ``controller`` chosen on the command line, or all of
    ``controllers`` (in their config order)."""
    if cfg.get("controller") is not None:
        return {cfg.controller.name: cfg.controller}
    chosen = dict(cfg.controllers)
    only = cfg.evaluation.get("only")
    if only:
        unknown = sorted(set(only) - set(chosen))
        if unknown:
            raise EvaluationError(
                f"evaluation.only: unknown controller(s) {', '.join(unknown)}; "
                f"configured: {', '.join(chosen)}"
            )
        chosen = {name: chosen[name] for name in only}
    return chosen


def disturbance_from_config(node: Mapping | None) -> Disturbance | None:
    """``None`` when ``node.joint`` is null, else a :class:`Disturbance`."""
    if node is None or node.get("joint") is None:
        return None
    sides = tuple(node.get("sides", ("right", "left")))
    return Disturbance(
        joint=str(node.joint),
        magnitude_nm=float(node.magnitude_nm),
        start_s=float(node.start_s),
        duration_s=float(node.duration_s),
        sides=sides,
    )


def run_controller(
    cfg: DictConfig,
    controller_cfg: DictConfig,
    reference: Reference,
    disturbance: Disturbance | None = None,
) -> list[Rollout]:
    """Closed-loop rollouts of one controller config: one run, or one per trained seed
    when the config has a ``scheduler`` (the proposed RBF-MFAC + TD3)."""
    physics = SitToStandPhysics.from_config(cfg.plant)
    error_bound = np.deg2rad(float(cfg.evaluation.error_bound_deg))
    step = float(cfg.evaluation.control_timestep_s)
    scheduler_cfg = controller_cfg.get("scheduler")
    if scheduler_cfg is None:
        controller = build_controller(controller_cfg, physics)
        return [simulate(physics, controller, reference, disturbance, None, error_bound, step)]
    from sts_repro.rl.policy import load_gain_scheduler

    rollouts = []
    for seed in scheduler_cfg.seeds:
        controller = build_controller(controller_cfg, physics)
        scheduler = load_gain_scheduler(scheduler_cfg, int(seed), controller_cfg)
        rollouts.append(
            simulate(
                physics,
                controller,
                reference,
                disturbance,
                scheduler,
                error_bound,
                step,
                name=f"{controller_cfg.name}_seed{seed}",
            )
        )
    return rollouts


def missing_policies(controller_cfg: DictConfig) -> list[str]:
    """Policy files a scheduled controller needs that do not exist."""
    scheduler_cfg = controller_cfg.get("scheduler")
    if scheduler_cfg is None:
        return []
    paths = [
        Path(str(scheduler_cfg.policy_path).format(seed=int(seed))) for seed in scheduler_cfg.seeds
    ]
    return [str(p) for p in paths if not p.exists()]


def seed_mean_rows(name: str, seed_rows: list[dict]) -> list[dict]:
    """Rows named ``name``: per joint, the mean over seeds of every metric."""
    frame = pd.DataFrame(seed_rows)
    rows = []
    for joint, group in frame.groupby("joint", sort=False):
        row = {"controller": name, "joint": joint}
        for column in ("rmse_deg", "mae_deg", "peak_error_deg", "rms_torque_nm", "peak_torque_nm"):
            row[column] = float(group[column].mean())
        row["diverged"] = bool(group["diverged"].any())
        times = group["diverged_time_s"].dropna()
        row["diverged_time_s"] = float(times.min()) if len(times) else None
        rows.append(row)
    return rows


def run(cfg: DictConfig) -> dict:
    """Evaluate the configured controllers; returns ``{"metrics": DataFrame, ...}``."""
    started = time.perf_counter()
    out_dir = Path(cfg.paths.evaluation_dir)
    reference = load_stage_reference(cfg)
    disturbance = disturbance_from_config(cfg.get("disturbance"))
    controllers = selected_controllers(cfg)
    rows, rollouts, skipped = [], [], {}
    for name, controller_cfg in controllers.items():
        missing = missing_policies(controller_cfg)
        if missing:
            skipped[name] = f"no trained policy ({missing[0]}); run `make train`"
            print(f"[evaluate] {name}: skipped, {skipped[name]}")
            continue
        t0 = time.perf_counter()
        runs = run_controller(cfg, controller_cfg, reference, disturbance)
        per_run = [row for r in runs for row in rollout_metrics(r)]
        rows.extend(per_run)
        if len(runs) > 1 or runs[0].controller != name:
            rows.extend(seed_mean_rows(name, per_run))
        rollouts.extend(runs)
        for r in runs:
            status = f"diverged at t = {r.diverged_time_s:.3f} s" if r.diverged else "ok"
            print(f"[evaluate] {r.controller}: {status} ({time.perf_counter() - t0:.1f} s)")
    if not rows:
        raise EvaluationError("no controller could be evaluated: " + "; ".join(skipped.values()))
    metrics = pd.DataFrame(rows)
    write_csv(out_dir / "metrics.csv", metrics)
    for r in rollouts:
        write_npz(out_dir / f"{r.controller}.npz", r.to_npz_dict())
    result = {"metrics": metrics, "rollouts": rollouts, "skipped": skipped, "out_dir": out_dir}
    result.update(write_outputs(cfg, metrics, rollouts, out_dir))
    result["wall_time_s"] = time.perf_counter() - started
    return result


def write_outputs(cfg: DictConfig, metrics: pd.DataFrame, rollouts: list[Rollout], out_dir: Path):
    """Table 8, Figs. 9-13 and the rerun recording; returns the paths written."""
    from sts_repro.report.figures import evaluation_figures
    from sts_repro.report.tables import write_table8, write_table9

    tables = write_table8(metrics, out_dir)
    print(tables[0].read_text())
    if metrics["controller"].str.contains("_seed").any() and "mfac" in set(metrics["controller"]):
        tables += write_table9(metrics, out_dir)
        print(tables[-1].read_text())
    figures = evaluation_figures(rollouts, out_dir / "figures", metrics=metrics)
    outputs = {"tables": tables, "figures": figures}
    if cfg.logging.enabled:
        outputs.update(log_evaluation(cfg, rollouts))
    return outputs


def log_evaluation(cfg: DictConfig, rollouts: list[Rollout], prefix: str = "evaluate") -> dict:
    """Off-screen videos of every run and the rerun recording ``<prefix>.rrd``."""
    from sts_repro.logging.recording import write_evaluation_recording
    from sts_repro.logging.video import render_rollout_video

    model = SitToStandPhysics.from_config(cfg.plant).model.ptr
    videos = {}
    if cfg.logging.video.enabled:
        settings = {k: v for k, v in cfg.logging.video.items() if k != "enabled"}
        for rollout in rollouts:
            path = Path(cfg.paths.video_dir) / f"{prefix}_{rollout.controller}.mp4"
            videos[rollout.controller] = render_rollout_video(model, rollout, path, **settings)
    recording = write_evaluation_recording(
        Path(cfg.paths.rerun_dir) / f"{prefix}.rrd",
        rollouts,
        model=model,
        videos=videos,
        prefix=prefix,
        scene_rate_hz=float(cfg.logging.scene_rate_hz),
        series_rate_hz=cfg.logging.series_rate_hz,
        application_id=str(cfg.logging.application_id),
    )
    return {"recording": recording, "videos": {k: v.path for k, v in videos.items()}}


def resolved_config(cfg: DictConfig) -> dict:
    return OmegaConf.to_container(cfg, resolve=True)
