# Primary config of the evaluation stage: `python -m pipelines.evaluate`.
# One controller: `controller=pid controller.kp.hip=250`; all of them: the default.
# The ablation ladder (`ablation`) runs with the default set; without it: `~controllers@ablation`.
defaults:
  - _self_
  - plant: default
  - paths: default
  - episode: default
  - evaluation: default
  - disturbance: default
  - logging: default
  - controller_model: nominal   # the uncertainty models (docs/uncertainty.md),
  - friction: none              # each at its neutral level
  - sensing: ideal
  - actuation: ideal
  - human: passive
  - controllers: paper
  - controllers@ablation: ablation   # the ablation ladder, beside Table 8's five
  - controller: null

hydra:
  job:
    chdir: false
  run:
    dir: ${paths.artifacts_dir}/hydra/evaluate
