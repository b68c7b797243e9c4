#!/usr/bin/env bash
# The same fleet runs several times over: one scenario, one coordination, the same seeds,
# SAMPLES times, each against a fresh embedded planner. At 20 times real time on a small
# machine the timing of the service's threads decides much of a fleet's outcome, and one
# sample of 20 `fleet-large` runs has given from 107 to 179 contacts on one commit: a
# change is judged against this spread, not against one sample. Writes one Simulator
# report per sample into bench/fleet/out/samples/ and a table (samples.py): per sample the
# contacts (robot-robot, obstacle, wall), robots home and clean runs; then the mean, the
# least and the most.
#
#   bash bench/fleet/samples.sh                          # fleet-large, reactive, 3 x 20 runs (25 min)
#   SCENARIO=fleet RUNS=50 SAMPLES=2 bash bench/fleet/samples.sh
#   COORDINATION=schedule SKIP_BUILD=1 bash bench/fleet/samples.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
scenario=${SCENARIO:-fleet-large}
coordination=${COORDINATION:-reactive}
runs=${RUNS:-20}
samples=${SAMPLES:-3}
speedup=${SPEEDUP:-20}
seed=${SEED:-1}
out=bench/fleet/out/samples
mkdir -p "$out"
[[ "${SKIP_BUILD:-0}" == 1 ]] || cargo build --release -p sim-client --bin sim-client
sim=./target/release/sim-client
reports=()
for k in $(seq 1 "$samples"); do
    report="$out/$scenario-$coordination-$k.json"
    echo "== sample $k of $samples: $scenario, $coordination, $runs runs from seed $seed, speedup $speedup"
    start=$(date +%s)
    "$sim" run --scenario "$scenario" --embedded-planner --coordination "$coordination" \
        --runs "$runs" --seed "$seed" --speedup "$speedup" --no-progress --report "$report" | tail -n 2 || true
    echo "   $(( $(date +%s) - start )) s wall"
    reports+=("$report")
done
python3 bench/fleet/samples.py "${reports[@]}"
