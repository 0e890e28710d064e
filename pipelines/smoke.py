"""`make smoke`: every stage of `make reproduce` end to end at a tiny budget, into
``artifacts/smoke/``.

It is `make reproduce` (:mod:`pipelines.reproduce`) with :data:`SMOKE_OVERRIDES` before
the command line's: each override reaches the stages whose config has its key, as
``ARGS`` does. The budget: 1 s rollouts (the disturbances start at 0.5 s); one TD3 seed
of two 1 s episodes, learning from the 32nd transition on mini-batches of 32 (so that it
updates); two subjects for the population training; two Optuna trials; a disturbance
grid of 5 controllers x 2 joints x 2 magnitudes; the study at one level per axis
(``conf/uncertainty/smoke.yaml``). Its REPORT.md says first that it is a smoke run
(``report.smoke``). Its numbers show that the pipeline runs; they reproduce nothing.
After the stages it checks that each stage left its recordings.

    python -m pipelines.smoke [override ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

from hydra import compose, initialize_config_dir

from pipelines import reproduce
from sts_repro.stages.train import recording_path

SMOKE_OVERRIDES: tuple[str, ...] = (
    "paths.artifacts_dir=artifacts/smoke",
    "report.smoke=true",
    "controllers.proposed.scheduler.seeds=[0]",
    "controllers.proposed_population.scheduler.seeds=[0]",
    "train.episodes=2",
    "train.population.size=2",
    "td3.batch_size=32",
    "td3.learning_starts=32",
    # one thread: the runs are too short for the thread governor's probe to pay
    "train.torch_threads=[1]",
    "env.duration_s=1",
    "evaluation.duration_s=1",
    "disturbance.start_s=0.5",
    "disturbance.duration_s=0.25",
    "sweep.joints='hip,knee'",
    "sweep.magnitudes_nm=[0,12]",
    "uncertainty=smoke",
)

# The one recording of each stage that records (with logging.enabled) but does not
# train, below paths.rerun_dir; the training stages write one per seed (recording_path).
RECORDINGS: dict[str, str] = {
    "reference": "reference.rrd",
    "evaluate": "evaluate.rrd",
    "sweep": "sweep.rrd",
    "uncertainty": "uncertainty.rrd",
}
TRAINING_STAGES = ("train", "train_population")


def stage_configs(overrides: list[str]) -> dict[str, object]:
    """Every stage's composed config under ``overrides``, routed as `make reproduce`
    routes them (:func:`pipelines.reproduce.overrides_for`)."""
    configs = {}
    for stage in reproduce.STAGES:
        routed = reproduce.overrides_for(stage.config, overrides)
        with initialize_config_dir(config_dir=str(reproduce.CONF_DIR), version_base=None):
            configs[stage.name] = compose(
                config_name=stage.config, overrides=[o for o in routed if not o.startswith("hydra")]
            )
    return configs


def expected_recordings(configs: dict[str, object]) -> dict[str, list[Path]]:
    """``{stage: [recording path, ...]}``: one per stage that records, one per seed for
    the training stages (their ``train.seeds``)."""
    expected = {
        stage: [Path(str(configs[stage].paths.rerun_dir)) / name]
        for stage, name in RECORDINGS.items()
    }
    for stage in TRAINING_STAGES:
        cfg = configs[stage]
        expected[stage] = [recording_path(cfg, int(seed)) for seed in cfg.train.seeds]
    return expected


def main(argv: list[str]) -> int:
    overrides = [*SMOKE_OVERRIDES, *argv]
    code = reproduce.main(overrides)
    if code != 0:
        return code
    expected = expected_recordings(stage_configs(overrides))
    missing = [str(p) for paths in expected.values() for p in paths if not p.exists()]
    if missing:
        print(f"error: smoke: recordings missing: {', '.join(missing)}", file=sys.stderr)
        return 1
    print(f"[smoke] {sum(map(len, expected.values()))} recordings, one per stage and seed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
