# GAIL (imitation's, through sb3_odirl.GAIL), trained in each pair's TARGET on the
# source's bundled demonstrations: the paper's GAIL baseline. Same generator and
# discriminator settings as AIRL.

OdirlPointMaze-target-v1:
  inherit: airl

OdirlPointMazeHardExploration-target-v0:
  inherit: airl

# HalfCheetah: imitation's GAIL (softplus of the logit) with AIRL's generator and discriminator settings
# and an output-normalized reward; GAIL(policy_reward="logit") is the candidate against its collapse.
OdirlHalfCheetah-target-v0: &cheetah
  inherit: airl
  policy_reward: softplus
  normalize_reward_output: true

OdirlAnt-target-v0:
  inherit: airl

# In the locomotion SOURCES, on their own demonstrations (no dynamics shift): GAIL beside
# AIRL where imitation should work (issue #12).
OdirlHalfCheetah-source-v0:
  <<: *cheetah

OdirlAnt-source-v0:
  inherit: airl
