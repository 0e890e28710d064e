"""What more than one stage runs, below the stages (which never import each other).

- :mod:`~sts_repro.runs.subject`: a subject's plant and reference from config.
- :mod:`~sts_repro.runs.controller`: a controller config's closed-loop rollouts on a plant
  and a reference.
"""
