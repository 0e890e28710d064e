# Primary config of the train stage: `make train` (= `python -m pipelines.train`) trains
# every seed of the proposed controller (controllers.proposed.scheduler.seeds) in one
# process, as one TD3 agent group on one or two torch threads, whichever is faster. Examples:
#   make train ARGS="td3.exploration.sigma=0.2"      # a TD3 hyperparameter, all seeds
#   make train ARGS="controllers.proposed.scheduler.seeds=[0,1,2,3,4]"   # the seed list of train, evaluate and sweep
#   python -m pipelines.train train.episodes=5
# A grid of configs, one process (all seeds) per config, each in its own folder:
#   make train ARGS="--multirun td3.tau=0.005,0.01 train.out_dir='${paths.training_dir}/tau_${td3.tau}' hydra.launcher.n_jobs=1"
defaults:
  - /schema/train@_here_   # the keys and their types: sts_repro/config/train.py
  - _self_
  - plant: default
  - paths: default
  - episode: default
  - td3: paper
  - controller: rbf_mfac          # the low-level controller inside the env (Table 5 nominal gains)
  - controller@controllers.proposed: proposed   # read for its scheduler.seeds only
  - logging: default
  - controller_model: nominal   # the uncertainty models (docs/uncertainty.md),
  - friction: none              # each at its neutral level
  - sensing: ideal
  - actuation: ideal
  - human: passive
  # The launcher must be chosen here or on the command line: Hydra ignores a launcher
  # override inside a swept experiment config.
  - override hydra/launcher: joblib_per_core

# The reference config its subjects' references are built from, for
# train.randomize=population only (conf/train_population.yaml); the paper's training
# reads the reference artifact (train.reference_path).
reference: null

train:
  # One list for train, evaluate and sweep: the seeds whose policies the proposed
  # controller loads.
  seeds: ${controllers.proposed.scheduler.seeds}
  reference_path: ${paths.reference_dir}/reference.npz
  out_dir: ${paths.training_dir}  # checkpoint.pt here, each seed's artifacts in seed_<k>/
  episodes: 100               # Table 7 / Fig. 14
  max_episode_steps: null     # null: the whole reference (10 s / 0.02 s = 500, Table 7)
  checkpoint_every: 5         # episodes between checkpoints (and at the end)
  resume: true                # continue from <out_dir>/checkpoint.pt when it exists
  average_window: 5           # average_reward window (MATLAB ScoreAveragingWindowLength default)
  torch_threads: [1, 2]       # the run takes the faster, timing its own steps every 1000 (sts_repro/rl/thread_governor.py); [2]: always both cores
  log_every_episodes: 10      # one log line per this many episodes of all seeds together (and after the last)
  recording_name: train       # <paths.rerun_dir>/train_seed_<k>.rrd per seed (logging.enabled)

env:
  control_timestep_s: ${episode.control_timestep_s}   # Table 7 sample time: 20 physics ticks at 1 kHz
  duration_s: null            # null: the whole reference; e.g. 0.4 for a quick run
  unsafe_error_deg: ${episode.error_bound_deg}        # |q - q_d| beyond this on any joint ends the episode (terminated)
  # Eq. 30 weights (not in the paper). Signals in deg, deg/s, Nm; each square averaged over
  # the two legs. e2 ~ k1 e1 with k1 ~ 50-230 1/s, so w_v ~ 1/k1^2 weighs it like e1; the
  # torque term is a small effort penalty (a 100 Nm torque costs as much as 0.3 deg of error).
  reward:
    w_p: 1.0                  # per deg^2
    w_v: 1.0e-4               # per (deg/s)^2
    w_tau: 1.0e-5             # per Nm^2
    # Levers (sts_repro/rl/env.py), the paper's reading first:
    e2_k1: in_force           # in_force | nominal: the k1 of e2 = de1 + k1 e1 in the reward (Table 5's with nominal)
    weights: fixed            # fixed (w_p, w_v, w_tau above) | normalised: per joint, each term divided by its mean over an episode at the nominal gains, times its share
    tracking_share: 0.3333333333333333   # normalised: the e1 term's share at the nominal gains (1/3 equal shares; e.g. 0.8 tracking-dominant), the other two split the rest
  # Each observation component is divided by its scale so that all are O(1) for the
  # networks (the paper gives no normalisation). The errors' own size on the plant is
  # e1 ~ 0.1 deg, e2 ~ 10 deg/s: `env.obs_scale.e1_deg=0.1 env.obs_scale.e2_deg_s=10`
  # matches them (the lever "observation scales").
  obs_scale:
    e1_deg: 1.0
    e2_deg_s: 100.0
    q_deg: 90.0
    q_d_deg: 90.0
    tau_prev_nm: 100.0
    rho: 1.0

hydra:
  job:
    chdir: false
  run:
    dir: ${paths.artifacts_dir}/hydra/train
  sweep:
    dir: ${paths.training_dir}/jobs
    subdir: ${hydra.job.num}
