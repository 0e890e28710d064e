# The plant is its controllers' model (an oracle, an upper bound): SMC reads the plant's
# own M(q) and bias at its true state every tick, LQR designs on the plant's inertia.
defaults:
  - /schema/controller_model@_here_   # the keys and their types: sts_repro/config/uncertainty_models.py
  - _self_

source: plant
plant: null
