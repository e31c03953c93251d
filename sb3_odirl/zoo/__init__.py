"""The rl-baselines3-zoo integration: our algorithms in rl_zoo3's train, enjoy and optimize.

- :mod:`sb3_odirl.zoo.config`: the bundled YAML hyperparameters (``zoo_configs/``), read for our
  own runners the way the zoo reads them;
- :mod:`sb3_odirl.zoo.integration`: registration into rl_zoo3, the YAML checks, the optuna samplers.

The commands are ``python -m sb3_odirl.train`` and ``python -m sb3_odirl.enjoy``.
"""
