# TD3 gain scheduler: the paper's Table 7 where it gives a value; otherwise a stated choice.
# Three independent agents (hip, knee, ankle), one TorchRL ("agents",) group.
defaults:
  - /schema/td3@_here_   # the keys and their types: sts_repro/config/td3.py
  - _self_

network: agent_group_mlp    # agent_group_mlp (batched baddbmm MLP) | multiagent_mlp (TorchRL MultiAgentMLP); same maths
actor_hidden: [128, 128]    # Table 7
critic_hidden: [128, 128]   # Table 7
activation: relu            # hidden layers; not in the paper (MATLAB's default TD3 networks use ReLU)
num_critics: 2              # Table 7
gamma: 0.995                # Table 7 discount factor
tau: 0.005                  # Table 7 target smoothing factor (xi of Eq. 38)
batch_size: 256             # Table 7 mini-batch size
actor_lr: 1.0e-3            # Table 7, Adam
critic_lr: 1.0e-3           # Table 7, Adam
loss_function: l2           # squared TD error, Eq. 36 (TorchRL's default would be smooth_l1)
policy_delay: 2             # delayed actor + target updates (TD3; MATLAB PolicyUpdateFrequency/TargetUpdateFrequency default 2)
target_policy_noise: 0.2    # Table 7 target policy smoothing std
target_noise_clip: 0.5      # Table 7 clipping range [-0.5, 0.5]
exploration:
  sigma: 0.3                # Table 7 exploration noise std
  decay_rate: 1.0e-5        # Table 7; MATLAB rule per agent step: sigma <- max(sigma_min, sigma * (1 - decay_rate))
  sigma_min: 0.0            # MATLAB StandardDeviationMin; never reached in 50,000 steps (0.3 -> 0.18)
buffer_size: 100000         # > the 50,000 transitions of 100 episodes, so nothing is ever evicted (MATLAB default 1e6)
learning_starts: 256        # first update once the buffer holds one mini-batch (MATLAB starts learning at MiniBatchSize)
updates_per_step: 1         # gradient updates (critic) per agent step
deactivate_vmap: true       # TD3Loss option: a python loop over the two critics instead of vmap, whose batching rule splits baddbmm into bmm + add (3-9 % of an update at 1-5 seeds)
init_random_frames: 0       # not in the paper (MATLAB has none): agent steps of uniform random actions in [-1, 1] before the policy acts and learning starts (TorchRL's sota td3 uses init_random_frames)
critic: independent         # independent (the paper: Q_j(s_j, a_j)) | centralised: Q_j(s_j, a_hip, a_knee, a_ankle), the actions of its seed's three agents
