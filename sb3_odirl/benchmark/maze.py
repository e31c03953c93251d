"""``python -m sb3_odirl.benchmark.maze``: :mod:`sb3_odirl.benchmark.compare` with the maze as its default env.

Kept under this name because the committed maze results were made with it. The default is
now the paper's maze (``OdirlPointMaze-target-v1``); the results made before it existed were
on ``OdirlPointMazeHardExploration-target-v0`` (then ``OdirlPointMaze-target-v0``): pass
``--env OdirlPointMazeHardExploration-target-v0`` to rerun their commands.
"""

from sb3_odirl.benchmark.compare import main

if __name__ == "__main__":
    main(prog="python -m sb3_odirl.benchmark.maze")
