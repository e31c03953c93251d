# PPO on the ground-truth reward in each TARGET: the oracle (speed benchmark, and how
# good the generator can get when the reward is right). The generator's settings.

OdirlPointMaze-target-v1:
  inherit: generator

OdirlPointMaze-source-v1:
  inherit: generator

OdirlPointMazeHardExploration-target-v0:
  inherit: generator

OdirlPointMazeHardExploration-source-v0:    # the oracle in the source: does this generator solve the task where the gap is open?
  inherit: generator

OdirlHalfCheetah-target-v0:
  inherit: generator

OdirlAnt-target-v0:
  inherit: generator

# In the locomotion SOURCES: the generator's ceiling where the demonstrations were recorded
# (the reference beside AIRL and GAIL in the source, issue #12).
OdirlHalfCheetah-source-v0:
  inherit: generator

OdirlAnt-source-v0:
  inherit: generator
