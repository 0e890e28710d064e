# Settings shared by every reference source (included by synthetic.yaml and opensim.yaml;
# not a source on its own). The paper (Sec. 2.2): 6 Hz low-pass, 10 s, 1 kHz.
source: ???
cutoff_hz: 6.0        # zero-phase Butterworth low-pass, applied at the raw sampling rate
filter_order: 4       # the paper gives no order; 4 run forwards and backwards (sosfiltfilt)
duration_s: 10.0      # the rise window is stretched to this duration
rate_hz: 1000.0       # resampled at the physics rate; velocities/accelerations from a cubic spline

# Phase boundaries (sts_repro/reference/phases.py): Push-Up at trunk-flexion onset (hip
# flexion velocity above onset_fraction of its peak), Mid-Stand at seat-off (hip peak),
# Stand at mid_fraction of the knee extension, Final Stand at final_fraction of both the
# hip and knee extension.
phases:
  onset_fraction: 0.05
  mid_fraction: 0.5
  final_fraction: 0.95
