# Where stages read and write. Relative paths resolve against the directory `make` runs in
# (Hydra does not change directory: version_base=None, hydra.job.chdir=false).
defaults:
  - /schema/paths@_here_   # the keys and their types: sts_repro/config/outputs.py
  - _self_

artifacts_dir: artifacts
reference_dir: ${paths.artifacts_dir}/reference
training_dir: ${paths.artifacts_dir}/training
evaluation_dir: ${paths.artifacts_dir}/evaluation
sweep_dir: ${paths.artifacts_dir}/sweep
report_dir: ${paths.artifacts_dir}/report
rerun_dir: ${paths.artifacts_dir}/rerun
video_dir: ${paths.artifacts_dir}/videos
bench_dir: ${paths.artifacts_dir}/bench
