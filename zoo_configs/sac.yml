# SAC experts, trained in each pair's SOURCE domain (the paper: "The expert policy
# is trained with SAC performed on the source domain"). rl-zoo format, keyed by env id.
# Budgets are sized for 2 CPU cores (about 60 SAC steps/s with train_freq 1):
# see docs/experts.md for the measured returns and wall times.

OdirlPointMazeHardExploration-source-v0:
  n_timesteps: !!float 6e4
  policy: 'MlpPolicy'
  learning_starts: 1000
  batch_size: 256
  buffer_size: 100000
  gamma: 0.99
  # 64x64 never got within the goal radius in calibration; 256x256 did from 20k steps.
  policy_kwargs: "dict(net_arch=[256, 256])"

# rl-zoo's MuJoCo defaults (HalfCheetah-v3/Ant-v3: MlpPolicy, learning_starts 10000;
# SB3's SAC defaults otherwise: 256x256, lr 3e-4, batch 256, tau 0.005, gamma 0.99,
# ent_coef auto), with budgets cut from 1e6 to what 2 cores can train.
OdirlHalfCheetah-source-v0:
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  learning_starts: 10000
  buffer_size: 300000

# Ant: 5e5 was not enough (evaluations at 410k-440k: 2722, 2423, 2392, 2516, with
# episodes that still fall early); the best evaluation at 6e5 (3143) met the floor over
# the bundle's 25 episodes (rl-zoo trains Ant for 1e6).
OdirlAnt-source-v0:
  n_timesteps: !!float 6e5
  policy: 'MlpPolicy'
  learning_starts: 10000
  buffer_size: 500000
