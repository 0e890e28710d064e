"""What every stage entry point shares: one-line errors, exit codes, timing records."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from sts_repro.artifacts import write_json

PACKAGES = (
    "torch",
    "torchrl",
    "tensordict",
    "mujoco",
    "dm-control",
    "hydra-core",
    "rerun-sdk",
    "numpy",
    "scipy",
    "opencv-python-headless",
    "av",
)


def package_versions() -> dict[str, str]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def stage_config(cfg: DictConfig) -> dict:
    """The resolved config without Hydra's own node (unresolvable outside a job)."""
    plain = OmegaConf.to_container(cfg, resolve=False)
    plain.pop("hydra", None)
    return OmegaConf.to_container(OmegaConf.create(plain), resolve=True)


def run_stage(stage: str, run: Callable[[DictConfig], dict], cfg: DictConfig, out_dir: str) -> dict:
    """Run ``run(cfg)``; a ``ValueError`` (bad input, bad config) becomes one line on
    stderr and exit code 2. On success, ``<out_dir>/timing.json`` records the wall time,
    the resolved config and the package versions for the report."""
    started = time.perf_counter()
    try:
        result = run(cfg)
    except (ValueError, FileNotFoundError, KeyError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        print(f"error: {stage}: {message}", file=sys.stderr)
        sys.exit(2)
    wall = time.perf_counter() - started
    write_json(
        Path(out_dir) / "timing.json",
        {
            "stage": stage,
            "wall_time_s": wall,
            "config": stage_config(cfg),
            "packages": package_versions(),
        },
    )
    print(f"[{stage}] done in {wall:.1f} s")
    return result
