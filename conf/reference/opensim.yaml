# An OpenSim inverse-kinematics .mot file as the source (sts_repro/reference/opensim.py).
defaults:
  - /schema/reference/opensim@_here_   # the keys and their types: sts_repro/config/reference.py
  - common
  - _self_

source: opensim
opensim:
  # Relative paths resolve against the directory `make` runs in; the recording lives
  # beside the repository and is never copied into it.
  path: ../shared/data/opensim/STS1_first_rise.mot
  side: right             # right | left | mean (of both sides)
  in_degrees: null        # null: read inDegrees from the header; true/false overrides it
  signs: {hip: 1, knee: 1, ankle: 1}   # q_model = sign * q_opensim (gait2392's knee: -1)
  # The trunk is read from pelvis_tilt and lumbar_extension (positive: tipped backwards),
  # as the plant's lumbar flexion giving its torso the recorded angle to the world
  # (sts_repro/reference/opensim.py); a file without them is refused.
  # The arms: recorded (arm_flex_<side>, elbow_flex_<side>, positive forward / flexed;
  # a file without them is refused) or along_torso (hanging throughout, your choice).
  arms: recorded
  # While seated: hold (knee and ankle at the first sample until seat-off, the hip peak,
  # released to the recording with a minimum-jerk blend over seated_release_fraction of
  # the cycle, so the thighs stay on the seat) or recorded (their seated drift lifts the
  # plant's hips off the seat: docs/reproduction-notes.md, the reference).
  seated: hold
  seated_release_fraction: 0.1
  # The plant's hips must leave its seat within this fraction of the cycle after the
  # reference's seat-off (the hip peak, where the seat carries nothing); a rise whose
  # hips stay on the seat longer is refused (skipped under rise=all, with its reason).
  seat_lag_max_fraction: 0.05
  # Which rise of the file (sts_repro/reference/rises.py): auto (the first complete
  # one), k (the k-th, from 1) or all (one reference each, under rises/rise_<k>/;
  # docs/recordings.md). The stage lists every rise it finds first.
  rise: auto
  window:                 # a hand-chosen window in the file's time, s, overriding rise;
    start_s: null         # it must start seated. null: the first rise's bound
    end_s: null
  detect:
    onset_speed_deg_s: 10.0   # trunk-flexion onset: hip flexion slower than this before it
    upright_knee_deg: 20.0    # the first knee / hip minimum after seat-off must be below
    upright_hip_deg: 20.0
    seated_hip_min_deg: 45.0  # seated: hip and knee flexed at least this much ...
    seated_knee_min_deg: 60.0
    seated_knee_speed_deg_s: 30.0   # ... with the knee slower than this
