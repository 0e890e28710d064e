# The default source: the project's own parametric sit-to-stand with trunk flexion,
# balanced on the plant (sts_repro/reference/synthetic.py). Angles in degrees, times as
# fractions of the cycle; docs/reproduction-notes.md give the source of each value.
defaults:
  - /schema/reference/synthetic@_here_   # the keys and their types: sts_repro/config/reference.py
  - common
  - _self_

source: synthetic
synthetic:
  raw_rate_hz: 100.0      # generated like a motion-capture record (OpenCap: 100 Hz) ...
  raw_duration_s: 2.5     # ... over a natural length, then the paper's processing
  seated_deg: ${plant.postures_deg.seated}    # {hip, knee, ankle, trunk, shoulder, elbow}: the start
  final_deg: ${plant.postures_deg.standing}
  # Lumbar flexion per degree of hip flexion while the thighs are on the seat: 1 : 3
  # before lift-off (Tully et al. 2005, Gait & Posture; the shared recording: 1 : 2.2).
  lumbar_per_hip: 0.333
  # The arm swing: from the seated arms (seated_deg) the shoulders flex and the elbows
  # extend with the hips on the seat, to these angles at seat-off, then go to final_deg
  # with the rise. The shared recording's right arm at seat-off (its hip peak, after the
  # reference's 6 Hz low-pass), docs/reproduction-notes.md: arm_flex 107.6, elbow_flex 88.8 deg.
  seat_off_arms_deg: {shoulder: 107.6, elbow: 88.8}
  timing:
    trunk_flexion_start: 0.08
    seat_off: 0.38        # the knee starts to extend here; the recording: 33-40 %
    rise_end: 0.85
  balance:
    com_margin_m: 0.02    # COM at least this far in front of the heel from seat-off on
    hip_max_deg: 125.0    # 5 deg inside the plant's hip range (plant.joints.range_deg.hip)
    hip_min_deg: -30.0
    ankle_range_deg: [-35.0, 35.0]   # 5 deg inside plant.joints.range_deg.ankle
    softness_m: 0.015     # width of the smooth minimum between target and reach
