# The generator (PPO) and budget shared by every method trained in a TARGET domain:
# AIRL, GAIL and ODIRL (through airl.yml) and the PPO oracle (ppo.yml) all inherit
# these with `inherit: generator`. Not an algorithm of its own; keyed by env id.

# The paper's maze (OdirlPointMaze v1). One generator for every method and both domains.
# Tuned on seeds 100-102 (docs/results-paper-maze.md): log_std_init -1 keeps the
# policy's -log pi from swamping f in AIRL's logit (at std 1 the discriminator never
# separates the generator's samples); for the adversarial methods the log-std is then
# cloned from the demonstrations anyway (airl.yml's bc_pretrain_samples).
OdirlPointMaze-target-v1: &paper_maze
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  n_envs: 8
  n_steps: 256            # x 8 envs = 2048 target steps per round
  batch_size: 256
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.995            # the paper's code
  gae_lambda: 0.95
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

OdirlPointMaze-source-v1:   # AIRL in the source (the no-shift reference) and the PPO oracle there
  <<: *paper_maze

OdirlPointMazeHardExploration-target-v0: &maze
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  n_envs: 8
  n_steps: 256            # x 8 envs = 2048 target steps per round
  batch_size: 256
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.995            # the paper's code
  gae_lambda: 0.95
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64])"

# The same in the maze's SOURCE, for the PPO oracle there only (how hard the source's
# task is for this generator; no method trains in a source).
OdirlPointMazeHardExploration-source-v0:
  <<: *maze

# HalfCheetah (issue #12; tuned on seed 100 in the source, docs/results-locomotion.md): rl-zoo's tuned
# HalfCheetah-v3 PPO (its hyperparams/ppo.yml: 20 epochs of 64, lr 2.06e-5, gamma 0.98, lambda 0.92,
# clip 0.1) with its 512 samples per round from 8 envs x 64 steps, 64x64 ReLU nets (the update's cost
# here) and log_std_init -1 instead of its -2 (at -2 the generator finds the expert's actions so
# improbable that AIRL's logit separates the classes through -log pi alone); normalized features.
# gamma 0.98 is rl-zoo's (the paper's code has 0.995).
OdirlHalfCheetah-target-v0: &locomotion
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_envs: 8
  n_steps: 64             # x 8 envs = 512 target steps per round
  batch_size: 64
  n_epochs: 20
  learning_rate: !!float 2.0633e-5
  gamma: 0.98
  gae_lambda: 0.92
  clip_range: 0.1
  ent_coef: 0.000401762
  vf_coef: 0.58096
  max_grad_norm: 0.8
  policy_kwargs: "dict(log_std_init=-1, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  normalize_policy_features: true   # imitation's NormalizeFeaturesExtractor (RunningNorm)

# Ant (issue #12; tuned on seed 100 in the source, docs/results-locomotion.md): rl-zoo's own Ant-v3
# PPO (its hyperparams/ppo.yml: SB3's PPO defaults with normalized observations), its 2,048 samples per
# round from 8 envs x 256 steps, log_std_init -1 (rl-zoo's AntBulletEnv) and gamma 0.99 (rl-zoo's;
# the paper's code has 0.995). On the true source reward it walks (0.76 of the expert at 1M); with
# HalfCheetah's generator (lr 2e-5) it stood still to 300k. Trained with the health check's end made an
# absorbing state (odirl_envs.locomotion.AbsorbingTermination; a fixed 1,000-step horizon, as AIRL-style
# rewards need, whose learned reward can still price the end), every evaluation in the registered Ant,
# which terminates. Screened on tuning seeds 100-101 (docs/results-locomotion.md): with the plain fixed
# horizon (terminate_when_unhealthy: false, the earlier setting) the target policy of seed 100 hops above
# the health check's z range and loses 58% of its evaluation episodes over 10 points, with the absorbing
# state 4% (seed 101: 20%); source 0.63 / 0.86 of the expert (fixed horizon, seed 100: 0.91).
OdirlAnt-target-v0: &ant
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_envs: 8
  n_steps: 256            # x 8 envs = 2048 target steps per round
  batch_size: 64
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1)"
  normalize_policy_features: true   # imitation's NormalizeFeaturesExtractor (RunningNorm)
  env_kwargs: {absorbing_termination: true}

# The same generator in the locomotion SOURCES, for AIRL trained where the demonstrations
# were recorded (the paper's "AIRL on source", and the check that imitation works at all
# when the dynamics match).
OdirlHalfCheetah-source-v0:
  <<: *locomotion

OdirlAnt-source-v0:
  <<: *ant
