"""What a stage records about the software that ran it."""

from __future__ import annotations

import hashlib
from importlib import metadata
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent

PACKAGES: tuple[str, ...] = (
    "torch",
    "torchrl",
    "tensordict",
    "mujoco",
    "dm-control",
    "hydra-core",
    "rerun-sdk",
    "numba",
    "numpy",
    "scipy",
    "matplotlib",
    "pandas",
    "opencv-python-headless",
    "av",
)


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed versions (``importlib.metadata``); "not installed" when absent."""
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def source_digest() -> str:
    """SHA-256 of every ``.py`` file of the package (relative path and content): what a
    cached result must be recomputed for when the code changes."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()
