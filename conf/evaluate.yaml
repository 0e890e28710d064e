# Primary config of the evaluation stage: `python -m pipelines.evaluate`.
# One controller: `controller=pid controller.kp.hip=250`; all of them: the default.
defaults:
  - _self_
  - plant: default
  - paths: default
  - disturbance: default
  - logging: default
  - controllers: paper
  - controller: null

evaluation:
  reference_path: ${paths.reference_dir}/reference.npz
  duration_s: null          # evaluate the first duration_s of the reference; null = all of it
  error_bound_deg: 30.0     # a tracking error beyond this marks a run diverged
  control_timestep_s: 0.02  # the agent step (TD3 acts at 50 Hz)
  only: null                # e.g. [pid, smc]: a subset of `controllers`

hydra:
  job:
    chdir: false
  run:
    dir: ${paths.artifacts_dir}/hydra/evaluate
