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

# Ant (issue #12; tuned on seed 100 in the source): AIRL's generator, but imitation's GAIL-Ant
# discriminator share (its tuned_hps gail_seals_ant: 8 updates of 32 + 32 per round of 16,384 generator
# samples, 1.6% of them seen per round): 1 update of 32 + 32 per round of 2,048. With AIRL's 16 updates of
# 512 + 512 (each generator sample seen 4 times) the discriminator's accuracy was 0.97-1.00 on the
# generator throughout, its reward softplus(logit) ~ 0 on their samples, and GAIL ended at -0.01 of the
# expert (seed 100; report seeds 0 and 1: 0.02, 0.19); with 1 x 32, 0.62 (accuracy 0.69-0.94). The report
# seeds do not follow seed 100: with 1 x 32 seeds 0-2 end at 0.10 / 0.03 / 0.04 (docs/results-locomotion.md).
# AIRL keeps its 16 x 512: its logit f - log pi is held back by -log pi, GAIL's is not.
OdirlAnt-target-v0: &ant
  inherit: airl
  demo_batch_size: 32
  n_disc_updates_per_round: 1

# In the locomotion SOURCES, on their own demonstrations (no dynamics shift): GAIL beside
# AIRL where imitation should work (issue #12).
OdirlHalfCheetah-source-v0:
  <<: *cheetah

OdirlAnt-source-v0:
  <<: *ant
