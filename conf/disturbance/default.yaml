# A constant external joint torque over a window (paper Sec. 4.4), through qfrc_applied.
# joint: null means no disturbance. Positive magnitudes act in the joint's positive
# (flexion / dorsiflexion) direction.
defaults:
  - /schema/disturbance@_here_   # the keys and their types: sts_repro/config/episode.py
  - _self_

joint: null            # hip | knee | ankle
magnitude_nm: 0.0
start_s: 5.0
duration_s: 1.0
sides: [right, left]   # the paper does not say; both legs by default
