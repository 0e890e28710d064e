"""`make bench`: closed loop vs raw MuJoCo, per-tick controller cost, TD3 throughput and
stage wall times, written to ``artifacts/bench/bench.json`` and ``BENCH.md``.

The TD3 settings (network, env observation scales) come from the train stage's config,
composed here with the same plant, paths and episode overrides.
"""

import logging
import os

# As pipelines/train.py, before torch is imported: the co-load probe trains as the train
# stage does, and the update benchmark's two threads are the training's.
os.environ.setdefault("OMP_WAIT_POLICY", "ACTIVE")

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from pipelines._stage import run_stage  # noqa: E402
from sts_repro.bench import run  # noqa: E402

_SHARED = ("plant", "paths", "episode")


@hydra.main(config_path="../conf", config_name="bench", version_base=None)
def main(cfg: DictConfig) -> None:
    overrides = [
        o for o in HydraConfig.get().overrides.task if o.lstrip("+~").split(".")[0] in _SHARED
    ]
    train_cfg = hydra.compose(config_name="train", overrides=overrides)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its per-buffer INFO lines
    run_stage("bench", lambda c: run(c, train_cfg), cfg, cfg.paths.bench_dir)


if __name__ == "__main__":
    main()
