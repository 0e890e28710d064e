# Primary config of `make train-population` (= `python -m pipelines.train_population`):
# the train stage with domain randomisation over a subject population
# (sts_repro/rl/randomize.py). Each episode runs on a subject drawn from a sample of the
# uncertainty study's adult population (conf/population/nhanes.yaml) with another seed,
# so the study never tests the scheduler on a person it trained on; each subject has its
# own plant and its own reference (`reference`, built on the subject's body as the study
# builds it). The uncertainty study evaluates the policies as `proposed_population`.
#   make train-population ARGS="train.population.size=10"
defaults:
  - train
  - /population@train.population: nhanes
  - reference: synthetic
  - controller@controllers.proposed_population: proposed_population
  - _self_

train:
  randomize: population
  seeds: ${controllers.proposed_population.scheduler.seeds}
  out_dir: ${paths.artifacts_dir}/training_population
  recording_name: train_population   # <paths.rerun_dir>/train_population_seed_<k>.rrd
  population:
    seed: 2027    # the training draw; the study tests on seed 2026

hydra:
  run:
    dir: ${paths.artifacts_dir}/hydra/train_population
  sweep:
    dir: ${paths.artifacts_dir}/training_population/jobs
