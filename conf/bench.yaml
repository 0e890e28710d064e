# Primary config of the benchmark: `make bench` (= `python -m pipelines.bench`).
# Writes ${paths.bench_dir}/bench.json and BENCH.md (and prints BENCH.md). Not a test:
# the figures are this machine's, under whatever load it carries (see sts_repro/bench/).
#   make bench ARGS="bench.repeats=9 bench.td3=false"
#   make bench ARGS="bench.only=[pid,proposed]"
defaults:
  - /schema/bench@_here_   # the keys and their types: sts_repro/config/bench.py
  - _self_
  - plant: default
  - paths: default
  - episode: default
  - evaluation: default     # duration_s null: the whole reference, one 10 s episode
  - controllers: paper

bench:
  only: null                # e.g. [pid, proposed]: a subset of `controllers`
  repeats: 5                # interleaved repetitions; the median is reported
  raw_steps: 10000          # raw mj_step steps per figure ...
  chunk_steps: 1000         # ... restarting from the held posture every chunk
  settle_s: 1.0             # PD settling of the held posture before its torques are frozen
  tick_calls: 5000          # controller calls per per-tick cost figure
  scheduler_calls: 2000     # TD3 actor calls per figure
  policy_seed: 0            # artifacts/training/seed_<k>/policy.pt if it exists, else an untrained actor
  td3: true                 # TD3 env frames/s and gradient updates/s
  td3_updates: 300          # updates per variant and thread count
  td3_threads: [1, 2]       # torch threads of the update benchmark (training uses 2; slow when the other core is busy)
  td3_seeds: [1, 3, 5]      # seeds in one agent group of the update benchmark
  env_episodes: 1
  co_load_updates: 300      # training probe (the train seeds' group) idle and beside a nice -n 19 busy loop, per thread choice; 0: skip
  clock: process            # process (CPU time of this process) | wall (elapsed)

hydra:
  job:
    chdir: false
  run:
    dir: ${paths.artifacts_dir}/hydra/bench
