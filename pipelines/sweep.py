"""`make sweep`: the 0-12 Nm disturbance sweep as a Hydra multirun (Table 10).

Each job is one (controller, disturbed joint) and runs its magnitudes; when the multirun ends,
the :class:`AggregateSweep` callback gathers the cells. The grid is
``hydra.sweeper.params`` in ``conf/sweep.yaml``; the launcher is joblib (2 workers).
"""

import os

# One torch thread per job: the joblib workers already fill the cores. Set before torch
# is first imported (the workers inherit the environment).
os.environ.setdefault("OMP_NUM_THREADS", "1")

from typing import Any

import hydra
import torch
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from pipelines._stage import run_stage
from sts_repro.stages import sweep


class AggregateSweep(Callback):
    """Clears old cells when a multirun starts and aggregates them when it ends."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        sweep.clear_cells(config)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        run_stage("sweep", sweep.aggregate, config, config.paths.sweep_dir)


@hydra.main(config_path="../conf", config_name="sweep", version_base=None)
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    run_stage("sweep job", sweep.run, cfg, f"{cfg.paths.sweep_dir}/cells_timing")


if __name__ == "__main__":
    main()
