"""The disturbance sweep (paper Sec. 4.4, Table 10), one Hydra multirun job per cell.

Each job runs one controller (all trained seeds for the proposed one) with one
disturbance (joint, magnitude) and writes its rows to ``<sweep_dir>/cells/``;
:func:`aggregate` gathers the cells into ``robustness.csv``, Table 10 and the figure.
The disturbance acts on the tracking of every joint, so each job reports all three.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from sts_repro.artifacts import write_csv, write_npz
from sts_repro.evaluation.metrics import rollout_metrics
from sts_repro.evaluation.stage import (
    EvaluationError,
    disturbance_from_config,
    load_stage_reference,
    missing_policies,
    run_controller,
)

SERIES_RATE_HZ = 100.0
"""Rate of the time series a cell keeps for the sweep's rerun recording."""

ROBUSTNESS_COLUMNS = (
    "controller",
    "seed",
    "disturbed_joint",
    "magnitude_nm",
    "joint",
    "rmse_deg",
    "peak_error_deg",
    "diverged",
    "diverged_time_s",
)


def cells_dir(cfg: DictConfig) -> Path:
    return Path(cfg.paths.sweep_dir) / "cells"


def clear_cells(cfg: DictConfig) -> None:
    """Forget the cells of an earlier sweep (called when a multirun starts)."""
    shutil.rmtree(cells_dir(cfg), ignore_errors=True)


def run(cfg: DictConfig) -> dict:
    """One sweep cell: ``cfg.controllers[cfg.sweep.controller]`` under ``cfg.disturbance``."""
    key = cfg.sweep.get("controller")
    if key is None or str(key) not in cfg.controllers:
        raise EvaluationError(
            f"sweep.controller={key!r}: expected one of {', '.join(cfg.controllers)}"
        )
    if cfg.disturbance.get("joint") is None:
        raise EvaluationError("sweep: disturbance.joint must be one of hip, knee, ankle")
    disturbance = disturbance_from_config(cfg.disturbance)
    controller_cfg = cfg.controllers[str(key)]
    name = str(controller_cfg.name)
    missing = missing_policies(controller_cfg)
    if missing:
        print(f"[sweep] {name}: skipped, no trained policy ({missing[0]})")
        return {"rows": []}
    reference = load_stage_reference(cfg)
    rows, series = [], {}
    stride = max(1, round(1.0 / (SERIES_RATE_HZ * reference.dt_s)))
    for rollout in run_controller(cfg, controller_cfg, reference, disturbance):
        seed = rollout.controller.rsplit("_seed", 1)[1] if "_seed" in rollout.controller else ""
        series[f"seed{seed}_t"] = rollout.t[::stride]
        series[f"seed{seed}_error_deg"] = np.rad2deg(rollout.error[::stride])
        series[f"seed{seed}_torque_nm"] = rollout.torque[::stride]
        for row in rollout_metrics(rollout):
            if row["joint"] == "average":
                continue
            rows.append(
                {
                    "controller": name,
                    "seed": seed,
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
    write_npz(cells_dir(cfg) / f"{cell}.npz", series)
    write_csv(cells_dir(cfg) / f"{cell}.csv", pd.DataFrame(rows, columns=ROBUSTNESS_COLUMNS))
    print(f"[sweep] {name} {disturbance.joint} {disturbance.magnitude_nm:g} Nm: {len(rows)} rows")
    return {"rows": rows}


def write_recording(cfg: DictConfig, cell_files: list[Path]) -> Path:
    """``<rerun_dir>/sweep.rrd`` from the cells' time series."""
    from sts_repro.logging.recording import write_sweep_recording

    cells = []
    for csv_path in cell_files:
        first = pd.read_csv(csv_path, dtype={"seed": str}).iloc[0]
        with np.load(csv_path.with_suffix(".npz")) as arrays:
            seeds = sorted({k.split("_", 1)[0][4:] for k in arrays.files})
            for seed in seeds:
                cells.append(
                    {
                        "controller": first["controller"],
                        "disturbed_joint": first["disturbed_joint"],
                        "magnitude_nm": first["magnitude_nm"],
                        "seed": seed,
                        "t": arrays[f"seed{seed}_t"],
                        "error_deg": arrays[f"seed{seed}_error_deg"],
                        "torque_nm": arrays[f"seed{seed}_torque_nm"],
                    }
                )
    return write_sweep_recording(
        Path(cfg.paths.rerun_dir) / "sweep.rrd",
        cells,
        application_id=str(cfg.logging.application_id),
    )


def aggregate(cfg: DictConfig) -> dict:
    """Gather the cells into ``robustness.csv``, ``table10.md`` and the sweep figure."""
    from sts_repro.report.figures import sweep_figure
    from sts_repro.report.tables import write_table10

    files = sorted(cells_dir(cfg).glob("*.csv"))
    if not files:
        raise EvaluationError(f"{cells_dir(cfg)}: no sweep cells to aggregate")
    frame = pd.concat([pd.read_csv(f, dtype={"seed": str}) for f in files], ignore_index=True)
    frame["seed"] = frame["seed"].fillna("")
    frame = frame.sort_values(["controller", "disturbed_joint", "magnitude_nm", "joint", "seed"])
    out_dir = Path(cfg.paths.sweep_dir)
    write_csv(out_dir / "robustness.csv", frame)
    markdown = write_table10(frame, out_dir)[0].read_text()
    figure = sweep_figure(frame, out_dir / "robustness")
    print(markdown)
    if cfg.get("logging") is not None and cfg.logging.enabled:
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
