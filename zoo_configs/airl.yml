# AIRL (imitation's, through sb3_odirl.AIRL), trained in each pair's TARGET on the
# source's bundled demonstrations: the paper's AIRL baseline. rl-zoo format, keyed by
# env id. `inherit: generator` takes generator.yml's entry (PPO, budget); ODIRL's and
# GAIL's entries inherit these in turn, so all share generator and discriminator.

# The paper's maze. Tuned on seeds 100-102 (docs/results-paper-maze.md): 16
# discriminator updates of 256 + 256 samples per round (4 of 1024 never separated the
# generator's samples), and the generator starts from behaviour cloning of the
# demonstrations (500k samples, ~33 passes), without which the policy saturates its
# actions within a few rounds and parks above the wall or in a corner.
OdirlPointMaze-target-v1: &paper_maze
  inherit: generator
  demo_batch_size: 256
  n_disc_updates_per_round: 16
  disc_learning_rate: !!float 3e-4
  bc_pretrain_samples: 500000

OdirlPointMaze-source-v1:   # AIRL in the source on its own demonstrations: the no-shift reference
  <<: *paper_maze

OdirlPointMazeHardExploration-target-v0: &discriminator
  inherit: generator
  demo_batch_size: 1024
  n_disc_updates_per_round: 4
  disc_learning_rate: !!float 3e-4

OdirlPointMazeHardExploration-source-v0:   # AIRL in the source ("AIRL on source")
  <<: *discriminator

# HalfCheetah (issue #12, tuned on seed 100 in the source): 16 discriminator updates of 512 + 512 per
# round of 512 generator samples, and the generator rewarded with the discriminator's logit
# f - log pi (the AIRL paper's and ODIRL's own policy objective; so no output normalization, which
# would scale f but not log pi): 0.46 of the expert at 1M (peak 0.50), against 0.40 with imitation's f,
# under which the generator narrowed until the discriminator needed no f.
OdirlHalfCheetah-target-v0: &cheetah
  inherit: generator
  demo_batch_size: 512
  n_disc_updates_per_round: 16
  disc_learning_rate: !!float 3e-4
  policy_reward: logit
  normalize_reward_output: false

# Ant (issue #12, tuned on seed 100 in the source): 16 discriminator updates of 512 + 512 per round of
# 2,048 generator samples (each seen 4 times, as in imitation's tuned recipes), the generator trained
# on imitation's f output-normalized (RunningNorm). AIRL reached 0.91 of the expert at 1M; with the
# logit f - log pi as the generator's reward (policy_reward: logit) the generator broadened until it
# flailed.
OdirlAnt-target-v0: &ant
  inherit: generator
  demo_batch_size: 512
  n_disc_updates_per_round: 16
  disc_learning_rate: !!float 3e-4
  normalize_reward_output: true

# AIRL in the SOURCE, on its own demonstrations (no dynamics shift): the paper's
# "AIRL on source" baseline, and a check of the imitation pipeline where it should work.
OdirlHalfCheetah-source-v0:
  <<: *cheetah

OdirlAnt-source-v0:
  <<: *ant
