"""`make reproduce`: reference -> train -> train_population -> tune -> evaluate -> sweep ->
uncertainty -> report, from nothing.

A stage is skipped when its outputs exist and its key (the stage's composed config with
the overrides, the content of its input artifacts, and the source of the package) is
the one stored beside its outputs by its last successful run. Overrides (``ARGS``) reach
every stage whose config has the key they set; e.g. ``controllers.pid.kp.hip=250``
reaches evaluate and the sweep (both read ``controllers``), ``plant.subject.mass_kg=90``
every stage with a plant.

    python -m pipelines.reproduce [override ...]
"""

from __future__ import annotations

import functools
import hashlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pipelines._stage import register_config_schemas
from sts_repro.artifacts import write_json
from sts_repro.provenance import source_digest

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
register_config_schemas()  # the stages' configs extend the schemas


@dataclass(frozen=True)
class Stage:
    name: str
    config: str
    multirun: bool
    inputs: tuple[str, ...]  # paths relative to paths.artifacts_dir (globs allowed)
    outputs: tuple[str, ...]


STAGES = (
    Stage("reference", "reference", False, (), ("reference/reference.npz",)),
    Stage("train", "train", False, ("reference/reference.npz",), ("training/seed_*/policy.pt",)),
    Stage(
        "train_population",
        "train_population",
        False,
        ("reference/reference.npz",),
        ("training_population/seed_*/policy.pt",),
    ),
    Stage("tune", "tune", False, ("reference/reference.npz",), ("tuning/best_scales.json",)),
    Stage(
        "evaluate",
        "evaluate",
        False,
        ("reference/reference.npz", "training/seed_*/policy.pt", "tuning/best_scales.json"),
        ("evaluation/metrics.csv",),
    ),
    Stage(
        "sweep",
        "sweep",
        True,
        ("reference/reference.npz", "training/seed_*/policy.pt"),
        ("sweep/robustness.csv",),
    ),
    Stage(
        "uncertainty",
        "uncertainty",
        True,
        # each subject's reference is built by the stage
        ("training/seed_*/policy.pt", "training_population/seed_*/policy.pt"),
        ("uncertainty/results.csv",),
    ),
    Stage(
        "report",
        "report",
        False,
        (
            "evaluation/metrics.csv",
            "evaluation/td3_improvement.csv",
            "sweep/robustness.csv",
            "uncertainty/results.csv",
            "training/seed_*/training_curve.csv",
        ),
        ("report/REPORT.md",),
    ),
)


def _key_of(override: str) -> str:
    key = override.split("=", 1)[0].lstrip("+~")
    return key.split(".", 1)[0].split("@", 1)[0]


def _has_path(base, override: str) -> bool:
    # A dotted override whose top-level node is a mapping reaches the stage only if the
    # whole path exists there: train reads controllers.proposed (its seed list), not
    # controllers.pid.
    key = override.split("=", 1)[0]
    if key.startswith(("+", "~")) or "@" in key or "/" in key or "." not in key:
        return True
    if not OmegaConf.is_dict(base.get(key.split(".", 1)[0])):
        return True
    missing = object()
    found = OmegaConf.select(base, key, default=missing, throw_on_resolution_failure=False)
    return found is not missing


@functools.cache
def _base_config(config_name: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name=config_name)


def overrides_for(config_name: str, overrides: list[str]) -> list[str]:
    """The overrides whose key the stage's config has (or a group it selects)."""
    base = _base_config(config_name)
    keys = set(base.keys()) | {"controller", "hydra"}
    if config_name not in ("evaluate", "sweep"):
        keys.discard("controller")
    return [o for o in overrides if _key_of(o) in keys and _has_path(base, o)]


def _hash_files(paths: list[Path], digest, root: Path) -> None:
    """Each file's path below ``root`` and the hash of its bytes, in path order: moving a
    file (``seed_0/policy.pt`` to ``seed_1/``) changes the key as editing it does."""
    for path in sorted(paths):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())


def stage_key(stage: Stage, overrides: list[str], artifacts: Path) -> str:
    """Hash of the composed config, the inputs and the package source."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(
            config_name=stage.config, overrides=[o for o in overrides if not o.startswith("hydra")]
        )
    digest = hashlib.sha256(OmegaConf.to_yaml(cfg, resolve=True).encode())
    for pattern in stage.inputs:
        _hash_files(list(artifacts.glob(pattern)), digest, artifacts)
    digest.update(source_digest().encode())
    _hash_files(list(CONF_DIR.rglob("*.yaml")), digest, CONF_DIR)
    return digest.hexdigest()


def outputs_exist(stage: Stage, artifacts: Path) -> bool:
    return all(any(artifacts.glob(pattern)) for pattern in stage.outputs)


def main(argv: list[str]) -> int:
    overrides = list(argv)
    artifacts = Path(
        next(
            (o.split("=", 1)[1] for o in overrides if o.startswith("paths.artifacts_dir=")),
            "artifacts",
        )
    )
    timings = {}
    for stage in STAGES:
        stage_overrides = overrides_for(stage.config, overrides)
        stamp = artifacts / ".stamps" / f"{stage.name}.json"
        key = stage_key(stage, stage_overrides, artifacts)
        if outputs_exist(stage, artifacts) and stamp.exists():
            if json.loads(stamp.read_text()).get("key") == key:
                print(f"[reproduce] {stage.name}: up to date, skipped")
                timings[stage.name] = {"skipped": True}
                continue
        command = [sys.executable, "-m", f"pipelines.{stage.name}"]
        if stage.multirun:
            command.append("--multirun")
        command += stage_overrides
        print(f"[reproduce] {stage.name}: {' '.join(command[2:])}", flush=True)
        started = time.perf_counter()
        code = subprocess.call(command, cwd=ROOT)
        wall = time.perf_counter() - started
        if code != 0:
            print(f"error: reproduce: stage {stage.name} failed (exit {code})", file=sys.stderr)
            return code
        write_json(stamp, {"key": key, "wall_time_s": wall})
        timings[stage.name] = {"skipped": False, "wall_time_s": wall}
        print(f"[reproduce] {stage.name}: {wall:.1f} s", flush=True)
    write_json(artifacts / "reproduce_timing.json", timings)
    total = sum(t.get("wall_time_s", 0.0) for t in timings.values())
    print(f"[reproduce] all stages done, {total:.1f} s of work")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
