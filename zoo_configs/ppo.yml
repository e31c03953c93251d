# PPO on the ground-truth reward in each TARGET: the oracle (speed benchmark, and how
# good the generator can get when the reward is right). The generator's settings.

OdirlPointMaze-target-v0:
  inherit: generator

OdirlHalfCheetah-target-v0:
  inherit: generator

OdirlAnt-target-v0:
  inherit: generator
