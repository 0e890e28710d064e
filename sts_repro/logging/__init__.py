"""rerun recordings and off-screen videos of the pipeline's stages.

- :mod:`sts_repro.logging.video`: MuJoCo off-screen rendering (EGL, OSMesa fallback)
  of a rollout to an H.264 MP4 with time, phase and controller drawn on each frame.
- :mod:`sts_repro.logging.scene`: the model's 3D scene (static geometry, body poses).
- :mod:`sts_repro.logging.recording`: ``.rrd`` files with default blueprints for the
  reference, the evaluation (time series, scene, video) and TD3 training.
"""
