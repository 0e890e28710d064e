"""The disturbance sweep (paper Sec. 4.4, Table 10), one Hydra multirun job per
controller and disturbed joint.

A job runs one controller (all trained seeds for the proposed one) under a disturbance of
one joint at each magnitude of ``sweep.magnitudes_nm``, on one compiled plant (the
disturbance is an applied torque, not part of the model), and writes each cell (joint,
magnitude) to ``<sweep_dir>/cells/<cell>.csv`` and its runs, at :data:`SERIES_RATE_HZ`, to
``<sweep_dir>/cells/<cell>/<run>.npz``; :func:`aggregate` gathers the cells into
``robustness.csv``, Table 10 and the figure. The disturbance acts on the tracking of
every joint, so each cell reports all three.

One job per cell cost more in Hydra than in the closed loop: its config composed twice
(0.31 s each: the sweeper checks every job's before launching any) and its plant built,
against 0.1-0.3 s of rollouts.
"""

from __future__ import annotations

import dataclasses
import logging
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from sts_repro.artifacts import write_csv
from sts_repro.evaluation.metrics import ROBUSTNESS_COLUMNS, rollout_metrics
from sts_repro.evaluation.rollout import Rollout
from sts_repro.logging.sweep import write_sweep_recording
from sts_repro.reference.trajectory import Reference
from sts_repro.report.figures import sweep_figure
from sts_repro.report.tables import write_table10
from sts_repro.runs.controller import disturbance_from_config, missing_policies, run_controller
from sts_repro.runs.subject import EvaluationError, load_stage_reference
from sts_repro.task import Disturbance, SitToStandPhysics

logger = logging.getLogger(__name__)

SERIES_RATE_HZ = 100.0
"""Rate of the time series a cell keeps for the sweep's rerun recording."""


def cells_dir(cfg: DictConfig) -> Path:
    return Path(cfg.paths.sweep_dir) / "cells"


def clear_cells(cfg: DictConfig) -> None:
    """Forget the cells of an earlier sweep (called when a multirun starts)."""
    shutil.rmtree(cells_dir(cfg), ignore_errors=True)


def run(cfg: DictConfig) -> dict:
    """The cells of one job: ``cfg.controllers[cfg.sweep.controller]`` under a disturbance
    of ``cfg.disturbance.joint`` at every magnitude of ``cfg.sweep.magnitudes_nm``."""
    key = cfg.sweep.controller
    if key is None or str(key) not in cfg.controllers:
        raise EvaluationError(
            f"sweep.controller={key!r}: expected one of {', '.join(cfg.controllers)}"
        )
    if cfg.disturbance.joint is None:
        raise EvaluationError("disturbance.joint must be one of hip, knee, ankle")
    magnitudes = [float(m) for m in cfg.sweep.magnitudes_nm]
    if not magnitudes:
        raise EvaluationError("sweep.magnitudes_nm: no magnitudes")
    controller_cfg = cfg.controllers[str(key)]
    missing = missing_policies(controller_cfg)
    if missing:
        logger.info("%s: skipped, no trained policy (%s)", controller_cfg.name, missing[0])
        return {"rows": []}
    window = disturbance_from_config(cfg.disturbance)
    reference = load_stage_reference(cfg)
    physics = SitToStandPhysics.from_config(cfg.plant, reference.seated_posture_deg(), cfg)
    rows = []
    for magnitude in magnitudes:
        disturbance = dataclasses.replace(window, magnitude_nm=magnitude)
        rows += run_cell(cfg, controller_cfg, reference, physics, disturbance)
    return {"rows": rows}


def run_cell(
    cfg: DictConfig,
    controller_cfg: DictConfig,
    reference: Reference,
    physics: SitToStandPhysics,
    disturbance: Disturbance,
) -> list[dict]:
    """One cell: the controller under ``disturbance`` on ``physics``; writes its CSV and
    runs and returns its rows."""
    name = str(controller_cfg.name)
    rows, runs = [], []
    stride = max(1, round(1.0 / (SERIES_RATE_HZ * reference.dt_s)))
    for rollout in run_controller(cfg, controller_cfg, reference, disturbance, physics):
        runs.append(rollout.every(stride))
        for row in rollout_metrics(rollout):
            if row["joint"] == "average":
                continue
            rows.append(
                {
                    "controller": name,
                    "seed": rollout.seed,
                    "disturbed_joint": disturbance.joint,
                    "magnitude_nm": disturbance.magnitude_nm,
                    "joint": row["joint"],
                    "rmse_deg": row["rmse_deg"],
                    "peak_error_deg": row["peak_error_deg"],
                    "diverged": row["diverged"],
                    "diverged_time_s": row["diverged_time_s"],
                }
            )
    cell = f"{name}__{disturbance.joint}__{disturbance.magnitude_nm:g}"
    for rollout in runs:
        rollout.to_npz(cells_dir(cfg) / cell / f"{rollout.run_name}.npz")
    frame = pd.DataFrame(rows, columns=ROBUSTNESS_COLUMNS).astype({"seed": "Int64"})
    write_csv(cells_dir(cfg) / f"{cell}.csv", frame)
    logger.info(
        "%s %s %g Nm: %d rows", name, disturbance.joint, disturbance.magnitude_nm, len(rows)
    )
    return rows


def write_recording(cfg: DictConfig, cell_files: list[Path]) -> Path:
    """``<rerun_dir>/sweep.rrd`` from the runs of every cell."""
    cells = []
    for csv_path in cell_files:
        first = pd.read_csv(csv_path).iloc[0]
        # The cell's runs sit in the directory named like its CSV without the suffix.
        for npz_path in sorted(csv_path.with_suffix("").glob("*.npz")):
            rollout = Rollout.from_npz(npz_path)
            cells.append(
                {
                    "controller": rollout.controller,
                    "disturbed_joint": first["disturbed_joint"],
                    "magnitude_nm": first["magnitude_nm"],
                    "seed": rollout.seed,
                    "t": rollout.t,
                    "error_deg": np.rad2deg(rollout.error),
                    "torque_nm": rollout.torque,
                }
            )
    return write_sweep_recording(
        Path(cfg.paths.rerun_dir) / "sweep.rrd",
        cells,
        application_id=str(cfg.logging.application_id),
    )


def aggregate(cfg: DictConfig) -> dict:
    """Gather the cells into ``robustness.csv``, ``table10.md`` and the sweep figure."""
    files = sorted(cells_dir(cfg).glob("*.csv"))
    if not files:
        raise EvaluationError(f"{cells_dir(cfg)}: no sweep cells to aggregate")
    frame = pd.concat([pd.read_csv(f, dtype={"seed": "Int64"}) for f in files], ignore_index=True)
    frame = frame.sort_values(["controller", "disturbed_joint", "magnitude_nm", "joint", "seed"])
    out_dir = Path(cfg.paths.sweep_dir)
    write_csv(out_dir / "robustness.csv", frame)
    markdown = write_table10(frame, out_dir)[0].read_text()
    figure = sweep_figure(frame, out_dir / "robustness")
    logger.info("%s", markdown)
    if cfg.logging.enabled:
        write_recording(cfg, files)
    diverged = frame[frame["diverged"].astype(bool)]
    return {
        "robustness": frame,
        "table10_markdown": markdown,
        "figure": figure,
        "n_cells": len(files),
        "n_diverged_rows": int(len(diverged)),
        "max_rmse_deg": float(np.nanmax(frame["rmse_deg"])),
    }
