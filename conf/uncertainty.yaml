# Primary config of the uncertainty study: `python -m pipelines.uncertainty --multirun`.
# It is the evaluation's config (plant, controllers, the closed loop's uncertainty
# models) plus the reference source (each subject gets its own reference) and the
# study's axes (conf/uncertainty/default.yaml). One job per axis and controller; a job
# runs its cells (levels x subjects x seeds) in one process and skips finished ones.
#   make uncertainty ARGS="uncertainty.axis=population,disturbance uncertainty.controller=pid,smc"
#   make uncertainty ARGS="uncertainty.population.size=10"
# On a cluster (hydra-submitit-launcher installed): ARGS="hydra/launcher=submitit_slurm".
defaults:
  - evaluate
  - reference: synthetic
  - uncertainty: default
  - override hydra/launcher: joblib_per_core
  - _self_

hydra:
  sweep:
    dir: ${uncertainty.out_dir}/jobs
    subdir: ${hydra.job.num}
  sweeper:
    params:
      # Jobs launch in this order (axis, then controller), the longest first: the
      # population axis, and the TD3 controllers with their five seeds each.
      uncertainty.axis: population,friction,sensing,actuation,human,disturbance
      uncertainty.controller: proposed,proposed_population,pid,lqr,smc,smc_oracle,mfac
  callbacks:
    aggregate:
      _target_: pipelines.uncertainty.AggregateUncertainty
