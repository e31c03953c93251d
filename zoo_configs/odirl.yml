# ODIRL, trained in each pair's TARGET on the source's bundled demonstrations.
# rl-zoo format, keyed by env id. `inherit: airl` takes that env's entry of airl.yml
# (generator, discriminator, budget) and adds ODIRL's own keys below it.

OdirlPointMaze-target-v1:
  inherit: airl
  alpha: 100.0                        # the paper's code
  correction: paper                   # Eq. (discriminator2)
  source_ratio: 30                    # the paper's r for PointMaze
  classifier_updates_per_round: 20    # the paper's code: one classifier step per 100 target steps
  dd_warmup_source: 256
  dd_warmup_updates: 100
  classifier_kwargs: {hidden_sizes: [256, 256], learning_rate: !!float 3e-4, input_noise: 0.0, batch_size: 64}

OdirlPointMazeHardExploration-target-v0:
  inherit: airl
  alpha: 100.0                        # the paper's code
  correction: paper                   # Eq. (discriminator2); see README for the variants
  source_ratio: 30                    # the paper's r for PointMaze
  # The paper's code: 100 classifier steps per 10,000-step iteration (rollout_length), that is
  # one per 100 target steps; our round is 8 x 256 = 2048 steps, hence 20.
  classifier_updates_per_round: 20
  dd_warmup_source: 256
  dd_warmup_updates: 100
  classifier_kwargs: {hidden_sizes: [256, 256], learning_rate: !!float 3e-4, input_noise: 0.0, batch_size: 64}

OdirlHalfCheetah-target-v0: &locomotion
  inherit: airl
  alpha: 100.0
  correction: paper
  source_ratio: 100                   # the paper's r for locomotion
  classifier_updates_per_round: 20
  dd_warmup_source: 256
  dd_warmup_updates: 100
  classifier_kwargs: {hidden_sizes: [256, 256], learning_rate: !!float 3e-4, input_noise: 0.0, batch_size: 64}

OdirlAnt-target-v0:
  <<: *locomotion
