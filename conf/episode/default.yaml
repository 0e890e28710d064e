# How often the TD3 agent acts and which tracking error ends a run: the one place of both.
# The evaluation (evaluation.control_timestep_s, evaluation.error_bound_deg) and the training
# environment (env.control_timestep_s, env.unsafe_error_deg) interpolate them, so
# `episode.error_bound_deg=20` reaches every stage.
defaults:
  - /schema/episode@_here_   # the keys and their types: sts_repro/config/episode.py
  - _self_

control_timestep_s: 0.02  # the agent step: Table 7 sample time, 20 physics ticks at 1 kHz (TD3 acts at 50 Hz)
error_bound_deg: 30.0     # |q - q_d| beyond this on any joint ends the run (evaluation: diverged; training: terminated)
