# AIRL (imitation's, through sb3_odirl.AIRL), trained in each pair's TARGET on the
# source's bundled demonstrations: the paper's AIRL baseline. rl-zoo format, keyed by
# env id. `inherit: generator` takes generator.yml's entry (PPO, budget); ODIRL's and
# GAIL's entries inherit these in turn, so all share generator and discriminator.

OdirlPointMaze-target-v1: &paper_maze
  inherit: generator
  demo_batch_size: 1024
  n_disc_updates_per_round: 4
  disc_learning_rate: !!float 3e-4

OdirlPointMaze-source-v1:   # AIRL in the source on its own demonstrations: the no-shift reference
  <<: *paper_maze

OdirlPointMazeHardExploration-target-v0: &discriminator
  inherit: generator
  demo_batch_size: 1024
  n_disc_updates_per_round: 4
  disc_learning_rate: !!float 3e-4

OdirlHalfCheetah-target-v0:
  <<: *discriminator

OdirlAnt-target-v0:
  <<: *discriminator

# AIRL in the SOURCE, on its own demonstrations (no dynamics shift): the paper's
# "AIRL on source" baseline, and a check of the imitation pipeline where it should work.
OdirlHalfCheetah-source-v0:
  <<: *discriminator

OdirlAnt-source-v0:
  <<: *discriminator
