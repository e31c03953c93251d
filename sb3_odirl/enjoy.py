"""``python -m sb3_odirl.enjoy --algo odirl --env OdirlPointMaze-target-v1 -f logs/``: rl_zoo3's own enjoy.

Loads a model trained by ``python -m sb3_odirl.train`` and runs its policy in the
target env, with every rl-zoo enjoy flag (``-n``, ``--exp-id``, ``--load-best``,
``--no-render``, ``--deterministic``, ...).
"""

from __future__ import annotations

import sys

from sb3_odirl.zoo.integration import register


def main(argv: list[str] | None = None) -> None:
    """Register our algorithms with rl_zoo3 and hand over to ``rl_zoo3.enjoy``."""
    register()
    import rl_zoo3.enjoy

    sys.argv = ["rl_zoo3.enjoy", *(sys.argv[1:] if argv is None else argv)]
    rl_zoo3.enjoy.enjoy()


if __name__ == "__main__":
    main()
