"""``python -m sb3_odirl.train --algo odirl --env OdirlPointMaze-target-v1 [zoo flags]``: rl_zoo3's own train.

Every rl-zoo flag works as in ``python -m rl_zoo3.train`` (``-n``, ``--seed``,
``--eval-freq``, ``--save-freq``, ``-tb``, ``-P``, ``-i``, ``--log-folder``,
``-params``, ``-optimize`` with ``--storage``, ...). Hyperparameters come from
``zoo_configs/<algo>.yml`` unless ``--conf-file`` names another file.
"""

from __future__ import annotations

import sys

from sb3_odirl.zoo.integration import ConfigError, register, zoo_argv


def main(argv: list[str] | None = None) -> None:
    """Register our algorithms with rl_zoo3, resolve the config, and hand over to ``rl_zoo3.train``."""
    register()
    import rl_zoo3.train

    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = zoo_argv(argv)
    except ConfigError as e:
        raise SystemExit(f"error: {e}") from None
    sys.argv = ["rl_zoo3.train", *args]
    rl_zoo3.train.train()


if __name__ == "__main__":
    main()
