# Hydra's joblib launcher with one worker per core of this 2-core machine.
# (Launcher settings live here, not in the primary configs, so that
# `hydra/launcher=submitit_local` or `submitit_slurm` can replace it on the command line.)
defaults:
  - joblib

n_jobs: 2
