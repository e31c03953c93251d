#!/usr/bin/env bash
# The paper's maze (OdirlPointMaze v1), report seeds 0-9, the zoo_configs settings: the references
# and the comparison of issue #11, and the rest of the paper's comparison (issue #16), through the
# one runner: two runs at a time (one per core), resumable (finished runs are skipped, a killed
# run continues from its last evaluation point), summaries rewritten after every run.
#   bash benchmarks/paper_maze/run_all.sh                 # everything of the plan
#   bash benchmarks/paper_maze/run_all.sh --methods AIRL  # a part of it (any runner option)
# The plan (methods per folder): sb3_odirl/benchmark/runner.py, PLANS["OdirlPointMaze"].
set -euo pipefail
cd "$(dirname "$0")/../.."
exec .venv/bin/python -m sb3_odirl.benchmark OdirlPointMaze "$@"
