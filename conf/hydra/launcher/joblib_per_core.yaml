# Hydra's joblib launcher with one worker per core of this 2-core machine.
# (Launcher settings live here, not in the primary configs, so that
# `hydra/launcher=submitit_local` or `submitit_slurm` can replace it on the command line.)
defaults:
  - joblib

n_jobs: 2
# Progress over the multirun's jobs: with every job dispatched at once joblib knows their
# number and prints "Done k out of n | elapsed: ... remaining: ..." about ten times a run.
pre_dispatch: all
verbose: 10
