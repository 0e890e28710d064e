# Primary config of the disturbance sweep: `python -m pipelines.sweep --multirun`.
# The grid below is the default; any of it can be overridden on the command line, e.g.
#   make sweep ARGS="sweep.controller=pid,smc disturbance.magnitude_nm=0,12"
#   make sweep ARGS="sweep.controller=pid controllers.pid.kp.hip=250"
# The controllers are the evaluation's (`controllers`), so one override such as
# controllers.pid.kp.hip=250 changes both stages.
# On a cluster: ARGS="hydra/launcher=submitit_slurm hydra.launcher.partition=<name>"
defaults:
  - /schema/sweep@_here_   # the keys and their types: sts_repro/config/sweep.py
  - _self_
  - plant: default
  - paths: default
  - episode: default
  - evaluation: default
  - disturbance: default
  - logging: default
  - controller_model: nominal   # the uncertainty models (docs/uncertainty.md),
  - friction: none              # each at its neutral level
  - sensing: ideal
  - actuation: ideal
  - human: passive
  - controllers: paper
  - override hydra/launcher: joblib_per_core

sweep:
  controller: null          # the cell's controller, a key of `controllers` (the grid sweeps it)
  # The grid's disturbances, as Hydra's sweeper reads them (comma-separated); a smaller grid:
  # `make sweep ARGS="sweep.magnitudes_nm='0,12'"` (or, one run, `disturbance.magnitude_nm=0,12`).
  joints: hip,knee,ankle
  magnitudes_nm: 0,3,6,9,12

hydra:
  job:
    chdir: false
  sweep:
    dir: ${paths.sweep_dir}/jobs
    subdir: ${hydra.job.num}
  sweeper:
    params:
      sweep.controller: pid,lqr,smc,mfac,proposed
      disturbance.joint: ${sweep.joints}
      disturbance.magnitude_nm: ${sweep.magnitudes_nm}
  callbacks:
    aggregate:
      _target_: pipelines.sweep.AggregateSweep
