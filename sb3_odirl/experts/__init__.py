"""Experts and demonstrations: everything the pairs' bundled data is made from.

- :mod:`sb3_odirl.experts.training`: SAC experts in each pair's source (resumable training,
  the best checkpoint by evaluation);
- :mod:`sb3_odirl.experts.demonstrations`: expert rollouts in imitation's format, the bundles
  (expert, source demonstrations, stats, the expert executed in the target), the random baseline;
- :mod:`sb3_odirl.experts.cli`: ``python -m sb3_odirl.experts {train,bundle,evaluate,random} PAIR``.

The bundled data itself is read by :mod:`odirl_envs.bundled` (``odirl_envs.load_demonstrations``).
"""
