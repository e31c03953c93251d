# AIRL (imitation's, through sb3_odirl.AIRL), trained in each pair's TARGET on the
# source's bundled demonstrations: the paper's AIRL baseline. rl-zoo format, keyed by
# env id. ODIRL's entries (odirl.yml) inherit these, so the two share the generator
# and discriminator settings by construction.

OdirlPointMaze-target-v0:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  n_envs: 8
  # generator: PPO (SB3 names)
  n_steps: 256            # x 8 envs = 2048 target steps per round
  batch_size: 256
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.995            # the paper's code
  gae_lambda: 0.95
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64])"
  # discriminator
  demo_batch_size: 1024
  n_disc_updates_per_round: 4
  disc_learning_rate: !!float 3e-4
  state_only: true        # g(s), as the paper's reward plots
