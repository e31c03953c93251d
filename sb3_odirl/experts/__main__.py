"""``python -m sb3_odirl.experts``: see :mod:`sb3_odirl.experts.cli`."""

from sb3_odirl.experts.cli import main

main()
