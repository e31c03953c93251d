# Behaviour cloning (imitation's, through sb3_odirl.BC) of the generator's policy on a pair's
# demonstrations: the simplest imitation, and a reference for the maze. n_timesteps counts
# demonstration samples (SB3's name kept): 100 passes over the 15,000 bundled transitions.
# The policy is the generator's (generator.yml's policy_kwargs).

OdirlPointMaze-target-v1: &paper_maze
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  batch_size: 256
  learning_rate: !!float 1e-3
  ent_weight: !!float 1e-3
  policy_kwargs: "dict(net_arch=[64, 64])"

# Locomotion: the generator's policy (generator.yml's policy_kwargs and feature normalization;
# tests/test_zoo.py checks they match), 100 passes over the 25 bundled source episodes.
OdirlHalfCheetah-target-v0:
  n_timesteps: !!float 2.5e6
  policy: 'MlpPolicy'
  batch_size: 256
  learning_rate: !!float 1e-3
  ent_weight: !!float 1e-3
  policy_kwargs: "dict(log_std_init=-1, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  normalize_policy_features: true

OdirlAnt-target-v0:
  n_timesteps: !!float 2.5e6
  policy: 'MlpPolicy'
  batch_size: 256
  learning_rate: !!float 1e-3
  ent_weight: !!float 1e-3
  policy_kwargs: "dict(log_std_init=-1)"
  normalize_policy_features: true
