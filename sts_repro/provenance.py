"""What a stage records about the software that ran it."""

from __future__ import annotations

from importlib import metadata

PACKAGES: tuple[str, ...] = (
    "torch",
    "torchrl",
    "tensordict",
    "mujoco",
    "dm-control",
    "hydra-core",
    "rerun-sdk",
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
