#!/usr/bin/env bash
# The paper's maze (OdirlPointMaze v1), report seeds 0-9, the zoo_configs settings: the references
# and the comparison of issue #11. Two workers (one per core), each a sequence of resumable
# `benchmark.compare` calls (finished runs are skipped); rerun this script to continue.
#   bash benchmarks/paper_maze/run_all.sh A   # worker A
#   bash benchmarks/paper_maze/run_all.sh B   # worker B
# Then the summaries: --summary-only with every method and seed marks what is still missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python
SEEDS=0,1,2,3,4,5,6,7,8,9
compare() { "$PY" -m sb3_odirl.benchmark.compare --seeds "$SEEDS" --evals 4 --episodes 20 "$@"; }
case "${1:?worker A, B or summary}" in
  A)
    compare --env OdirlPointMaze-target-v1 --methods "ODIRL (paper)" AIRL --out benchmarks/paper_maze
    compare --env OdirlPointMaze-source-v1 --methods AIRL --out benchmarks/paper_maze_source
    compare --env OdirlPointMaze-target-v1 --methods "ODIRL (consistent)" --out benchmarks/paper_maze
    ;;
  B)
    compare --env OdirlPointMaze-target-v1 --methods "AIRL (target demonstrations)" --out benchmarks/paper_maze
    compare --env OdirlPointMaze-target-v1 --methods BC "BC (target demonstrations)" "PPO (ground truth)" --out benchmarks/paper_maze
    compare --env OdirlPointMaze-target-v1 --methods GAIL "ODIRL (expert_neg)" --out benchmarks/paper_maze
    ;;
  summary)
    compare --env OdirlPointMaze-source-v1 --methods AIRL --out benchmarks/paper_maze_source --summary-only
    compare --env OdirlPointMaze-target-v1 --out benchmarks/paper_maze --summary-only --methods \
      "ODIRL (paper)" AIRL "AIRL (target demonstrations)" BC "BC (target demonstrations)" "PPO (ground truth)" \
      GAIL "ODIRL (consistent)" "ODIRL (expert_neg)"
    ;;
esac
