#!/usr/bin/env bash
# Fleet coordination side by side: the same scenarios and seeds with the service's
# `--coordination schedule` and `--coordination reactive`, each against an embedded planner.
# Writes one Simulator report per scenario and coordination into bench/fleet/out/ and a
# table (summary.csv, summary.md) made by summarise.py.
#
#   bash bench/fleet/coordination.sh            # 100 fleet, 100 fleet-swap, 20 fleet-large
#   RUNS_SCALE=0.1 bash bench/fleet/coordination.sh   # a tenth of the runs, for a quick look
#   SKIP_BUILD=1 ...                                    # use target/release/sim-client as it is
set -euo pipefail
cd "$(dirname "$0")/../.."
out=bench/fleet/out
mkdir -p "$out"
scale=${RUNS_SCALE:-1}
speedup=${SPEEDUP:-20}
seed=${SEED:-1}
[[ "${SKIP_BUILD:-0}" == 1 ]] || cargo build --release -p sim-client --bin sim-client
sim=./target/release/sim-client
runs_of() { python3 -c "import math,sys; print(max(1, math.ceil($1*$scale)))"; }
for entry in fleet:100 fleet-swap:100 fleet-large:20; do
    scenario=${entry%%:*}
    runs=$(runs_of "${entry##*:}")
    for coordination in schedule reactive; do
        echo "== $scenario, $coordination, $runs runs, seed $seed, speedup $speedup"
        start=$(date +%s)
        "$sim" run --scenario "$scenario" --embedded-planner --coordination "$coordination" \
            --runs "$runs" --seed "$seed" --speedup "$speedup" --no-progress \
            --report "$out/$scenario-$coordination.json" | tail -n 3 || true
        echo "   $(( $(date +%s) - start )) s wall"
    done
done
python3 bench/fleet/summarise.py "$out"
