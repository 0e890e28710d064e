"""rerun recordings and off-screen videos of the pipeline's stages.

- :mod:`sts_repro.logging.video`: MuJoCo off-screen rendering (EGL, OSMesa fallback)
  of a rollout to an H.264 MP4 with time, phase and controller drawn on each frame.
- :mod:`sts_repro.logging.scene`: the model's 3D scene (static geometry, body poses).
- :mod:`sts_repro.logging.recording`: an ``.rrd`` file written whole or not at all, and
  read back (:func:`~sts_repro.logging.recording.entity_components`).
- :mod:`sts_repro.logging.series`: colours, shape checks and whole-column time series.
- :mod:`sts_repro.logging.rollout`: a closed-loop rollout (time series, scene, video)
  and the evaluation's recording.
- :mod:`sts_repro.logging.reference`, :mod:`sts_repro.logging.training`,
  :mod:`sts_repro.logging.sweep`: the reference, TD3 training and the sweep.
- :mod:`sts_repro.logging.blueprints`: the layouts the recordings open on.

Entity paths read as sentences (each module's docstring lists its own), e.g.
``/evaluate/<controller>/<joint>/error_deg/right``, ``/reference/<joint>/angle_deg``,
``/train/episode/return/<joint>``.
"""
