#!/usr/bin/env bash
# The fault tests on the whole fleet, repeated: run i faults the fleet of seed i at an early,
# a mid-run or a late moment (3, 8 or 20 s after the first plan, in turn) and counts, for each
# fault kind, the runs in which every robot got home with no contact and every fault was seen.
#
#   deploy/fault-runs.sh            # 10 runs of B (planner crash + kill), C (partition), R (router)
#   RUNS=3 TESTS="B" deploy/fault-runs.sh
# Needs the image (deploy/build.sh); each run takes about 5 minutes (the fleet at wall-clock speed).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
runs=${RUNS:-10}
tests=${TESTS:-"B C R"}
out="${NOMOPP_FAULT_RUNS_OUT:-/tmp/nomopp-fault-runs}"
mkdir -p "$out"
moments=(3 8 20)
declare -A clean total
for i in $(seq 1 "$runs"); do
    after=${moments[$(( (i - 1) % 3 ))]}
    echo "== run $i: seed $i, faults $after s after the first plan"
    NOMOPP_SKIP_BUILD=1 NOMOPP_TESTS="$tests" NOMOPP_SIM_SEED="$i" NOMOPP_FAULT_AFTER_S="$after" \
        NOMOPP_FAULT_OUT="$out/run-$i" bash "$here/fault-test.sh" >"$out/run-$i.log" 2>&1 || true
    for t in $tests; do
        total[$t]=$(( ${total[$t]:-0} + 1 ))
        if grep -q "^ok   $t: report" "$out/run-$i.log" && ! grep -q "^FAIL $t" "$out/run-$i.log"; then
            clean[$t]=$(( ${clean[$t]:-0} + 1 ))
            echo "   $t clean"
        else
            echo "   $t NOT clean:"; grep -E "^FAIL $t|     $t" "$out/run-$i.log" | sed 's/^/      /' | head -8
        fi
    done
done
echo "== clean runs per fault kind ($runs runs, seeds 1-$runs, faults at 3 / 8 / 20 s in turn)"
for t in $tests; do echo "$t: ${clean[$t]:-0} of ${total[$t]}"; done
