# Primary config of the disturbance sweep: `python -m pipelines.sweep --multirun`.
# One job per controller and disturbed joint (the grid below); each job runs every
# magnitude of sweep.magnitudes_nm on one compiled plant. Any of it can be overridden, e.g.
#   make sweep ARGS="sweep.controller=pid,smc sweep.magnitudes_nm=[0,12]"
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
  controller: null          # the job's controller, a key of `controllers` (the grid sweeps it)
  # The grid's disturbed joints, as Hydra's sweeper reads them (comma-separated), and the
  # magnitudes every job runs (a list; it replaces disturbance.magnitude_nm). A smaller
  # sweep: `make sweep ARGS="sweep.joints=knee sweep.magnitudes_nm=[0,12]"`.
  joints: hip,knee,ankle
  magnitudes_nm: [0, 3, 6, 9, 12]

hydra:
  job:
    chdir: false
  sweep:
    dir: ${paths.sweep_dir}/jobs
    subdir: ${hydra.job.num}
  sweeper:
    params:
      # The proposed controller first: its jobs run five seeds, and the launcher's two
      # workers take the jobs in this order, so the long ones do not come last.
      sweep.controller: proposed,pid,lqr,smc,mfac
      disturbance.joint: ${sweep.joints}
  callbacks:
    aggregate:
      _target_: pipelines.sweep.AggregateSweep
