"""What the benchmark reports beside its own measurements: the machine it ran on, the last
training runs' summaries and the stages' wall times."""

from __future__ import annotations

import json
import os
import platform
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sts_repro.provenance import package_versions, read_stamps


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str | None:
    """The CPU's ``model name`` in ``cpuinfo`` (Linux), or None where there is none."""
    try:
        lines = cpuinfo.read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        key, _, value = line.partition(":")
        if key.strip() == "model name":
            return value.strip()
    return None


def machine_info() -> dict[str, Any]:
    """Platform, CPU model, CPUs, Python and package versions, date and the 1-min load
    average."""
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model() or platform.processor() or platform.machine(),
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


def stage_wall_times(artifacts_dir: Path) -> dict[str, Any]:
    """Wall time per stage of the last ``make reproduce`` (``.stamps``: the whole stage
    process, imports and Hydra included) and each stage's own ``timing.json`` (its
    ``run(cfg)``)."""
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
