# rerun recordings and off-screen videos (sts_repro/logging). Output directories are
# paths.rerun_dir and paths.video_dir.
defaults:
  - /schema/logging@_here_   # the keys and their types: sts_repro/config/outputs.py
  - _self_

enabled: true            # write the stage's .rrd under paths.rerun_dir
application_id: sts_repro
# Time series rate in the recording; null keeps every 1 kHz sample.
series_rate_hz: null
# Body poses of the 3D scene (mj_kinematics from qpos) per second of sim time.
scene_rate_hz: 50
video:
  enabled: true          # render each evaluated controller's run to paths.video_dir
  fps: 30
  width: 640             # even sizes (yuv420p)
  height: 480
  camera: side           # the plant's side camera
  # With Mesa on the CPU, shadows and 4x multisampling each cost ~4-5x the frame time.
  shadows: false
  multisamples: 0        # anti-aliasing samples; MuJoCo's default is 4
  crf: 23                # libx264 quality, lower is better
  preset: veryfast
