# Surrogate IRL (sb3_odirl.SurrogateIRL; issue #42, docs/transfer-method.md), trained in each pair's TARGET:
# I2L's surrogate demonstrations with a state-only g(s), the buffer-quality gate and the RND bonus (beta 2),
# the class's defaults. `inherit: i2l` takes I2L's entry, itself AIRL's (the comparison's generator,
# discriminator and budget), so only the method differs from the comparison's.

# The mazes: no behaviour-cloning start (AIRL's entry on the paper's maze clones 500k samples of the source
# expert's actions, which commits the generator to the route the wall cuts; tuning seeds 104-109: 5 of 6 at
# the goal without it, 3 of 6 with it).
OdirlPointMaze-target-v1:
  inherit: i2l
  bc_pretrain_samples: 0

OdirlPointMazeHardExploration-target-v0:
  inherit: i2l
  bc_pretrain_samples: 0

# HalfCheetah: AIRL's entry pays the generator the logit f - log pi, which the gate cannot scale (it scales
# the learned reward alone), so this pair takes Ant's AIRL form instead: imitation's f, output-normalized.
# Untuned. Tuning seed 100 with these settings ended at -285 at 1M, the buffer's quality at 0.02-0.05 all run long,
# so the gate paid the bonus nearly whole (benchmarks/tuning/locomotion_target/HalfCheetah_gate_f_norm).
OdirlHalfCheetah-target-v0:
  inherit: i2l
  policy_reward: f
  normalize_reward_output: true

OdirlAnt-target-v0:
  inherit: i2l
