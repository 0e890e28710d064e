# Primary config of the disturbance sweep: `python -m pipelines.sweep --multirun`.
# The grid below is the default; any of it can be overridden on the command line, e.g.
#   make sweep ARGS="controller=pid,smc disturbance.magnitude_nm=0,12"
# On a cluster: ARGS="hydra/launcher=submitit_slurm hydra.launcher.partition=<name>"
defaults:
  - _self_
  - plant: default
  - paths: default
  - disturbance: default
  - logging: default
  - controller: null
  - override hydra/launcher: joblib_per_core

evaluation:
  reference_path: ${paths.reference_dir}/reference.npz
  duration_s: null
  error_bound_deg: 30.0
  control_timestep_s: 0.02

hydra:
  job:
    chdir: false
  sweep:
    dir: ${paths.sweep_dir}/jobs
    subdir: ${hydra.job.num}
  sweeper:
    params:
      controller: pid,lqr,smc,mfac,proposed
      disturbance.joint: hip,knee,ankle
      disturbance.magnitude_nm: 0,3,6,9,12
  callbacks:
    aggregate:
      _target_: pipelines.sweep.AggregateSweep
