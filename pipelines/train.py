"""`make train`: the TD3 gain scheduler of every seed, trained in one process as one agent
group (``train.seeds``, the proposed controller's seeds; on one or two torch threads,
whichever its own timed steps find faster).

    python -m pipelines.train                       # the seeds of conf/controller/proposed.yaml
    python -m pipelines.train train.episodes=5
    python -m pipelines.train --multirun td3.tau=0.005,0.01 \\
        'train.out_dir=${paths.training_dir}/tau_${td3.tau}'       # one process per config

Rerunning after a kill resumes every seed from the last checkpoint.
"""

import os

from pipelines._stage import run_stage

# torch's second OpenMP thread keeps spinning between parallel regions; set before torch
# is imported. By default libgomp spins a short while and then sleeps, so it slept through
# every env step (1-3 ms) and each parallel region of the next update waited for it to
# wake: 15.8 against 11.7 ms per 3-seed update on an idle machine. Beside another busy
# process two threads are several times slower than one under every policy tried: the run
# then trains on one (train.torch_threads=[1, 2], sts_repro/rl/thread_governor.py, which
# also ends the spinning worker), with the same numbers bit for bit.
os.environ.setdefault("OMP_WAIT_POLICY", "ACTIVE")

import logging  # noqa: E402

import hydra  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from sts_repro.stages.train import run  # noqa: E402


@hydra.main(config_path="../conf", config_name="train", version_base=None)
def main(cfg: DictConfig) -> None:
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its per-buffer INFO lines
    run_stage("train", run, cfg, cfg.train.out_dir)


if __name__ == "__main__":
    main()
