"""``python -m sb3_odirl.benchmark PAIR``: the paper's comparison on one pair (:mod:`sb3_odirl.benchmark.runner`)."""

from sb3_odirl.benchmark.runner import main

if __name__ == "__main__":
    main()
