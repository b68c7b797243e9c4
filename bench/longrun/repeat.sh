#!/usr/bin/env bash
# One long-running `planner-service serve`, many simulators one after another: README's
# two-process commands run again and again against the same service (robot sessions,
# forgetting). Each run must succeed with no contact; at the end the service's status must
# hold only the last run's robots, and its memory is printed after every run.
#
#   bash bench/longrun/repeat.sh                 # 10 x warehouse-pickup, then 10 x fleet
#   RUNS=3 SCENARIOS="fleet" bash bench/longrun/repeat.sh
#   SKIP_BUILD=1 ...                              # use target/release as it is
# Output: bench/longrun/out/repeat.csv (one row per simulator run) and the status at the end.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=bench/longrun/out
mkdir -p "$out"
runs=${RUNS:-10}
scenarios=${SCENARIOS:-"warehouse-pickup fleet"}
speedup=${SPEEDUP:-20}
[[ "${SKIP_BUILD:-0}" == 1 ]] || cargo build --release -p planner-service -p sim-client --bins
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
ep="tcp/127.0.0.1:$port"
./target/release/planner-service serve --no-multicast-scouting -l "$ep" --robot-timeout-s 5 \
    >"$out/serve.log" 2>&1 &
svc=$!
trap 'kill "$svc" 2>/dev/null || true' EXIT
echo "run,scenario,success_rate,collisions,replans_mean,waits_mean,wall_s,service_rss_mb,tracked_robots" >"$out/repeat.csv"
failed=0
n=0
for scenario in $scenarios; do
    for i in $(seq 1 "$runs"); do
        n=$((n + 1))
        start=$(date +%s.%N)
        ./target/release/sim-client run --scenario "$scenario" -e "$ep" --no-multicast-scouting \
            --speedup "$speedup" --seed "$i" --no-progress --report "$out/run.json" >"$out/run.txt" 2>&1 || true
        wall=$(python3 -c "import time; print(f'{time.time()-$start:.1f}')")
        rss=$(awk '/VmRSS/ {printf "%.1f", $2/1024}' "/proc/$svc/status")
        tracked=$(./target/release/planner-service status --no-multicast-scouting -e "$ep" --json 2>/dev/null \
            | python3 -c 'import json,sys; s=json.load(sys.stdin); s=s[0] if isinstance(s,list) else s; print(len(s.get("robots",[])))' || echo "?")
        line=$(python3 - "$out/run.json" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
    print(f'{r["success_rate"]},{r["collisions"]},{r["replans_mean"]:.2f},{r["waits_mean"]:.2f}')
except Exception as e:
    print("0,?,?,?")
PY
)
        echo "$n,$scenario,$line,$wall,$rss,$tracked" | tee -a "$out/repeat.csv"
        [[ "$line" == 1.0,0,* ]] || failed=$((failed + 1))
        rm -f "$out/run.json"
    done
done
./target/release/planner-service status --no-multicast-scouting -e "$ep" >"$out/status.txt" 2>&1 || true
cat "$out/status.txt"
echo "repeat: $n runs against one service, $failed failed"
[[ $failed -eq 0 ]]
