# Ideal sensing: every controller sees the true joint angles and velocities.
defaults:
  - /schema/sensing@_here_   # the keys and their types: sts_repro/config/uncertainty_models.py
  - _self_

counts_per_rev: null         # encoder counts per revolution; null: exact angles
velocity: state              # state (the true qvel) | difference (filtered finite difference of the angle)
velocity_cutoff_hz: null     # the difference's first-order low-pass; null: none
angle_noise_deg: 0.0         # additive Gaussian noise, standard deviation
velocity_noise_deg_s: 0.0
seed: 0                      # the noise's generator (one draw per episode)
