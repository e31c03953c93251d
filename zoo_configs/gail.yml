# GAIL (imitation's, through sb3_odirl.GAIL), trained in each pair's TARGET on the
# source's bundled demonstrations: the paper's GAIL baseline. Same generator and
# discriminator settings as AIRL.

OdirlPointMaze-target-v1:
  inherit: airl

OdirlPointMazeHardExploration-target-v0:
  inherit: airl

OdirlHalfCheetah-target-v0:
  inherit: airl

OdirlAnt-target-v0:
  inherit: airl

# In the locomotion SOURCES, on their own demonstrations (no dynamics shift): GAIL beside
# AIRL where imitation should work (issue #12).
OdirlHalfCheetah-source-v0:
  inherit: airl

OdirlAnt-source-v0:
  inherit: airl
