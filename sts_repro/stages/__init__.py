"""The pipeline's stages: each module has a ``run(cfg) -> dict`` that a thin
``pipelines/<stage>.py`` entry point calls. A stage decides which files under
``artifacts/`` it reads and writes; the layers below read and write only the paths
they are given.

- :mod:`~sts_repro.stages.reference`: the 1 kHz reference and its check on the plant.
- :mod:`~sts_repro.stages.train`: the TD3 gain scheduler, one seed per job.
- :mod:`~sts_repro.stages.evaluate`: every controller on the plant (Tables 8, 9, Figs. 9-13).
- :mod:`~sts_repro.stages.sweep`: one controller x disturbed joint per job, and the aggregation
  into Table 10.
- :mod:`~sts_repro.stages.report`: REPORT.md from the other stages' artifacts.
"""
