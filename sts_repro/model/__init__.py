"""The MJCF model of the human-exoskeleton plant (see README.md beside this file)."""

from sts_repro.model.anthropometry import PlantConfigError, human_segments
from sts_repro.model.builder import build_model, exoskeleton_mass_kg, posture_qpos

__all__ = [
    "PlantConfigError",
    "build_model",
    "exoskeleton_mass_kg",
    "human_segments",
    "posture_qpos",
]
