# Primary config of the reference stage: `python -m pipelines.reference` / `make reference`.
#   make reference ARGS="reference.duration_s=8"
#   make reference ARGS="reference=opensim reference.opensim.path=/path/to/ik.mot"
defaults:
  - _self_
  - plant: default
  - paths: default
  - reference: synthetic

hydra:
  job:
    chdir: false
