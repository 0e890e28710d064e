# Primary config of the report stage: `python -m pipelines.report` / `make report`.
# Reads the artifacts of the other stages (metrics.csv is required) and writes
# artifacts/report/REPORT.md. The claim tolerances decide "reproduced" against "partly"
# (see sts_repro/report/claims.py), e.g. `make report ARGS="report.claims.improvement_pp=10"`.
defaults:
  - /schema/report@_here_   # the keys and their types: sts_repro/config/report.py
  - _self_
  - paths: default
  - plant: default          # the torque floor (Table 8's "required" row, claim C3)
  - disturbance: default    # its window (start_s, duration_s): the implied stiffness
  - reference@recording: opensim   # the shared recording's rises at the paper's 10 s

report:
  smoke: false             # true (`make smoke`): REPORT.md opens by saying it is a smoke run
  claims:
    improvement_pp: 15.0   # a percentage matches the paper's within this many points
    value_factor: 1.5      # an absolute value matches when ours/paper is in [1/f, f]
    insensitive_fraction: 0.1   # C4: our RMSE growth per Nm under this share of Table 10's: the test is insensitive

hydra:
  job:
    chdir: false
  run:
    dir: ${paths.artifacts_dir}/hydra/report
