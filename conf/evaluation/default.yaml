# Closed-loop runs of the evaluation, the disturbance sweep and the benchmark.
defaults:
  - /schema/evaluation@_here_   # the keys and their types: sts_repro/config/episode.py
  - _self_

reference_path: ${paths.reference_dir}/reference.npz   # run `make reference` first
duration_s: null          # evaluate the first duration_s of the reference; null = all of it
error_bound_deg: ${episode.error_bound_deg}          # a tracking error beyond this marks a run diverged
control_timestep_s: ${episode.control_timestep_s}    # the agent step (TD3 acts at 50 Hz)
only: null                # evaluate: e.g. [pid, smc], a subset of `controllers`
