"""The ``population`` group (``conf/population/nhanes.yaml``): the subjects the uncertainty
study and the population-trained scheduler (``train.population``) draw."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class PopulationConfig:
    """The subjects' distribution: ln(height / m) and ln(mass / kg) bivariate normal."""

    size: int
    seed: int
    log_height_mean: float
    log_height_sd: float
    log_mass_mean: float
    log_mass_sd: float
    log_correlation: float
