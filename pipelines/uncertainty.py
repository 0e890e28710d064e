"""`make uncertainty`: the uncertainty study as a Hydra multirun (Table 11).

Each job is one (axis, controller) of ``conf/uncertainty.yaml``'s sweep and runs that
pair's cells (levels x subjects x TD3 seeds) in its own process, skipping the finished
ones; when the multirun ends the :class:`AggregateUncertainty` callback gathers every
cell into ``results.csv``, Table 11, the figures and the recording. The launcher is
joblib (2 workers); ``hydra/launcher=submitit_slurm`` runs the same jobs on a cluster.
"""

import os

# One torch thread per job: the joblib workers already fill the cores. Set before torch
# is first imported (the workers inherit the environment).
os.environ.setdefault("OMP_NUM_THREADS", "1")

from typing import Any

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from pipelines._stage import run_stage
from sts_repro.stages import uncertainty


class AggregateUncertainty(Callback):
    """Aggregates the cells when the multirun ends (finished cells are kept: a rerun
    skips them)."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        run_stage("uncertainty", uncertainty.aggregate, config, config.uncertainty.out_dir)


@hydra.main(config_path="../conf", config_name="uncertainty", version_base=None)
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    hydra_cfg = HydraConfig.get()
    # A user's config directories (hydra.searchpath) reach the cells' configs too.
    searchpath = [o for o in hydra_cfg.overrides.hydra if o.startswith(uncertainty.SEARCHPATH)]
    overrides = [*hydra_cfg.overrides.task, *searchpath]
    job = f"{cfg.uncertainty.axis}__{cfg.uncertainty.controller}"
    run_stage(
        "uncertainty job",
        lambda c: uncertainty.run(c, overrides),
        cfg,
        f"{cfg.uncertainty.out_dir}/timing/{job}",
    )


if __name__ == "__main__":
    main()
