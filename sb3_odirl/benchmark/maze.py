"""``python -m sb3_odirl.benchmark.maze``: :mod:`sb3_odirl.benchmark.compare` on OdirlPointMaze (its default env).

Kept under this name because the committed maze results were made with it.
"""

from sb3_odirl.benchmark.compare import main

if __name__ == "__main__":
    main(prog="python -m sb3_odirl.benchmark.maze")
