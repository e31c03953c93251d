#!/usr/bin/env bash
# Issue #13: ODIRL (paper) with the replay and the classifiers+support DD estimators, beside the
# runs of benchmarks/paper_maze (AIRL, ODIRL (paper) with the classifiers: the same settings).
# Resumable (finished runs are skipped, a killed run continues from its last checkpoint).
#   bash benchmarks/dd_estimators/run_all.sh paper_maze   # the paper's maze, report seeds 0-9
#   bash benchmarks/dd_estimators/run_all.sh variants     # expert_neg and consistent with the replay DD
#   bash benchmarks/dd_estimators/run_all.sh summary
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python
METHODS=("ODIRL (paper, replay DD)" "ODIRL (paper, classifiers+support DD)")
# The variants with the replay DD (not the paper's corrections; docs/dd-estimators.md).
VARIANTS=("ODIRL (expert_neg, replay DD)" "ODIRL (consistent, replay DD)")
compare() { "$PY" -m sb3_odirl.benchmark.compare --evals 4 --episodes 20 "$@"; }
case "${1:?paper_maze or summary}" in
  paper_maze)
    compare --env OdirlPointMaze-target-v1 --seeds "${SEEDS:-0,1,2,3,4,5,6,7,8,9}" --methods "${METHODS[@]}" \
      --out benchmarks/dd_estimators/paper_maze
    ;;
  variants)
    compare --env OdirlPointMaze-target-v1 --seeds "${SEEDS:-0,1,2,3,4,5,6,7,8,9}" --methods "${VARIANTS[@]}" \
      --out benchmarks/dd_estimators/paper_maze
    ;;
  summary)
    compare --env OdirlPointMaze-target-v1 --seeds 0,1,2,3,4,5,6,7,8,9 --methods "${METHODS[@]}" "${VARIANTS[@]}" \
      --out benchmarks/dd_estimators/paper_maze --summary-only
    ;;
esac
