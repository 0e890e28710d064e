# Ideal actuation: the clipped command is the joint torque, on the tick it is computed.
defaults:
  - /schema/actuation@_here_   # the keys and their types: sts_repro/config/uncertainty_models.py
  - _self_

delay_ms: 0.0          # command delay, whole 1 ms physics ticks (a ring buffer)
bandwidth_hz: null     # first-order torque lag; null: none
