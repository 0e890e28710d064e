# Primary config of the tune stage: `make tune` (= `python -m pipelines.tune`) searches the
# best constant gain scales of RBF-MFAC (9 numbers: k1, k2, K_r per joint type, each in
# [0.5, 1.5]) with Optuna's TPE sampler, with the budget and score of TD3's training: one
# trial is one episode of the training environment (train.yaml's `env`, its reward and
# reference, `controller` at the Table 5 gains), scored by the sum of the three agents'
# episode returns. Everything of train.yaml applies, e.g.
#   make tune ARGS="tune.trials=20 env.duration_s=2"
defaults:
  - train                   # the training environment, reward and controller
  - /schema/tune@_here_     # the keys and their types: sts_repro/config/tune.py
  - _self_

tune:
  trials: ${train.episodes}   # the TD3 budget: 100 episodes (Table 7)
  seed: 0                     # TPE sampler seed
  start_scales: [1.0, 1.5]    # the first trials: the nominal gains, and all at the range's top
  out_dir: ${paths.artifacts_dir}/tuning   # best_scales.json, trials.csv

hydra:
  run:
    dir: ${paths.artifacts_dir}/hydra/tune
