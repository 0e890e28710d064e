# Primary config of the reference stage: `python -m pipelines.reference` / `make reference`.
#   make reference ARGS="reference.duration_s=8"
#   make reference ARGS="reference=opensim reference.opensim.path=/path/to/ik.mot"
# The stage writes <rerun_dir>/reference.rrd unless logging.enabled=false.
defaults:
  - _self_
  - plant: default
  - paths: default
  - reference: synthetic
  - logging: default

hydra:
  job:
    chdir: false
  run:
    dir: ${paths.artifacts_dir}/hydra/reference
