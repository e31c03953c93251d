# DYNAIL (sb3_odirl.DYNAIL; Panda-Shawn/DYNAIL), trained in each pair's TARGET on the
# source's bundled demonstrations: the closest published peer of ODIRL. `inherit: airl`
# takes that env's AIRL entry (generator, discriminator, budget): only the correction differs.
# eta from DYNAIL's scripts: 64 on its maze, 256 on HalfCheetah and Ant; the other defaults
# (clip 5 on DD, 20 on the generator's reward, classifiers 256x256 with input noise 1.0,
# Adam 1e-3, one classifier update per discriminator update) are the class's, its code's.

OdirlPointMaze-target-v1:
  inherit: airl
  eta: 64.0

OdirlPointMazeHardExploration-target-v0:
  inherit: airl
  eta: 64.0

OdirlHalfCheetah-target-v0:
  inherit: airl
  eta: 256.0

OdirlAnt-target-v0:
  inherit: airl
  eta: 256.0
