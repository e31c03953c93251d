# ODIRL, trained in each pair's TARGET on the source's bundled demonstrations.
# rl-zoo format, keyed by env id. `inherit: airl` takes that env's entry of airl.yml
# (generator, discriminator, budget) and adds ODIRL's own keys below it.

OdirlPointMaze-target-v1:
  inherit: airl
  alpha: 100.0                        # the paper's code
  correction: paper                   # Eq. (discriminator2)
  source_ratio: 30                    # the paper's r for PointMaze
  # The paper's maze run command (its README: --rollout_length 2000, epoch_cla at its default 100):
  # one classifier step per 20 target steps, about 102 per 2,048-step round. (Until 2026-12-17: 20 per
  # round, a fifth of it; those runs: benchmarks/earlier_settings/classifiers_20_per_round/.)
  classifier_update_interval: 20
  dd_warmup_source: 256
  dd_warmup_updates: 100
  classifier_kwargs: {hidden_sizes: [256, 256], learning_rate: !!float 3e-4, input_noise: 0.0, batch_size: 64}

OdirlPointMazeHardExploration-target-v0:
  inherit: airl
  alpha: 100.0                        # the paper's code
  correction: paper                   # Eq. (discriminator2); see README for the variants
  source_ratio: 30                    # the paper's r for PointMaze
  classifier_update_interval: 20      # as OdirlPointMaze-target-v1: the paper's maze command
  dd_warmup_source: 256
  dd_warmup_updates: 100
  classifier_kwargs: {hidden_sizes: [256, 256], learning_rate: !!float 3e-4, input_noise: 0.0, batch_size: 64}

# Locomotion: the paper's code's runs (its README: --rollout_length 50000 --epoch_disc 10 --epoch_cla 1
# --samp_fre 100) train the classifiers one step per 50,000-step iteration, right before that iteration's
# discriminator updates, and read DD from then on: 20 steps in 1M target steps. (Until 2026-12-17 these
# entries had 20 steps per round, 500x (Ant) and 2,000x (HalfCheetah) the paper's rate, under which
# ODIRL (paper) on Ant seed 0 collapsed: benchmarks/earlier_settings/, docs/results-locomotion.md.)
# The discriminator is AIRL's (airl.yml), the same for every method on a pair.
OdirlHalfCheetah-target-v0: &locomotion
  inherit: airl
  alpha: 100.0
  correction: paper
  source_ratio: 100                   # the paper's r for locomotion
  classifier_update_interval: 50000   # the paper's code: rollout_length 50000 / epoch_cla 1
  dd_warmup_source: 256
  dd_warmup_updates: 1                # DD from the first classifier step on, as in the paper's code
  classifier_kwargs: {hidden_sizes: [256, 256], learning_rate: !!float 3e-4, input_noise: 0.0, batch_size: 64}

OdirlAnt-target-v0:
  <<: *locomotion
