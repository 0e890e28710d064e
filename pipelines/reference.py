"""Reference stage: ``python -m pipelines.reference [overrides]`` (``make reference``)."""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from sts_repro.model.anthropometry import PlantConfigError
from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.stage import run


@hydra.main(config_path="../conf", config_name="reference", version_base=None)
def main(cfg: DictConfig) -> None:
    try:
        run(cfg)
    except (ReferenceDataError, PlantConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
