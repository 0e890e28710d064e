"""`make train`: the TD3 gain scheduler, one seed per job (Hydra multirun over seeds).

    python -m pipelines.train seed=0             # one seed
    python -m pipelines.train --multirun         # seeds 0,1,2 (conf/train.yaml), 2 workers

Rerunning after a kill resumes every seed from its last checkpoint.
"""

import logging
import os

import hydra
from omegaconf import DictConfig

from pipelines._stage import run_stage


@hydra.main(config_path="../conf", config_name="train", version_base=None)
def main(cfg: DictConfig) -> None:
    # One torch thread per job: the joblib workers already fill the cores.
    os.environ.setdefault("OMP_NUM_THREADS", str(cfg.train.torch_threads))
    import torch

    torch.set_num_threads(int(cfg.train.torch_threads))
    from sts_repro.rl.training import run

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its per-buffer INFO lines

    run_stage("train", run, cfg, cfg.train.out_dir)


if __name__ == "__main__":
    main()
