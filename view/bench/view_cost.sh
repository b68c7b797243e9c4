#!/usr/bin/env bash
# What a connected view costs the planner service: the `fleet` scenario (10 robots, states at
# 10 Hz, --speedup 1) against a planner-service process, all joined by a zenoh router as in
# the compose deployment (peers do not forward for each other), without and then with
# `planner-service view` plus a headless Chromium page open on it, alternating, REPEAT
# times each. Per run: the planner's CPU seconds (from /proc) and its Replan latency p50/p99
# (its own status, a fresh planner per run). Prints one line per run and the means.
#
#   view/bench/view_cost.sh                 # release binaries (builds them)
#   PROFILE=dev REPEAT=3 view/bench/view_cost.sh
#   BROWSER=0 view/bench/view_cost.sh       # the view with no page open
set -euo pipefail
cd "$(dirname "$0")/../.."
PROFILE=${PROFILE:-release}
REPEAT=${REPEAT:-2}
RUNS=${RUNS:-1}
CHROMIUM=${CHROMIUM:-chromium}
# BROWSER=0: the view without a page open (what the planner pays for the view alone).
BROWSER=${BROWSER:-1}
cargo build -q --profile "$PROFILE" -p planner-service -p sim-client
dir=$([ "$PROFILE" = dev ] && echo debug || echo "$PROFILE")
bin="${CARGO_TARGET_DIR:-target}/$dir"
tick=$(getconf CLK_TCK)
work=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"; }
trap cleanup EXIT
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
cpu_s() { awk -v t="$tick" '{print ($14+$15)/t}' "/proc/$1/stat"; }

one() { # $1: with view (0/1)
    local port vport router planner view= browser= c0 c1 t0 t1
    port=$(free_port)
    "$bin/planner-service" router --no-multicast-scouting -l "tcp/127.0.0.1:$port" >"$work/router.log" 2>&1 &
    router=$!; pids+=("$router")
    # A client-mode planner that finds no router at start exits: wait for the port first.
    for _ in $(seq 100); do (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break; sleep 0.1; done
    "$bin/planner-service" serve -m client --no-multicast-scouting -e "tcp/127.0.0.1:$port" --instance bench >"$work/planner.log" 2>&1 &
    planner=$!; pids+=("$planner")
    # Up once its liveliness token is seen (the port may not be open at the first tries).
    for _ in $(seq 50); do
        "$bin/planner-service" health -e "tcp/127.0.0.1:$port" --no-multicast-scouting --instance bench --timeout-s 2 >/dev/null 2>&1 && break
        sleep 0.2
    done
    if [ "$1" = 1 ]; then
        vport=$(free_port)
        "$bin/planner-service" view -m client --no-multicast-scouting -e "tcp/127.0.0.1:$port" --http "127.0.0.1:$vport" >"$work/view.log" 2>&1 &
        view=$!; pids+=("$view")
        for _ in $(seq 100); do curl -sf "http://127.0.0.1:$vport/api/state" >/dev/null && break; sleep 0.1; done
        [ "$BROWSER" = 1 ] && "$CHROMIUM" --headless=new --no-sandbox --disable-gpu --user-data-dir="$work/profile" --dump-dom \
            "http://127.0.0.1:$vport/?hold=60000" >"$work/dom.html" 2>/dev/null &
        [ "$BROWSER" = 1 ] && { browser=$!; pids+=("$browser"); }
    fi
    c0=$(cpu_s "$planner"); t0=$(date +%s.%N)
    "$bin/sim-client" run -m client --scenario fleet -e "tcp/127.0.0.1:$port" --no-multicast-scouting --speedup 1 \
        --runs "$RUNS" --seed 1 --no-progress >"$work/sim.log" 2>&1 || true
    c1=$(cpu_s "$planner"); t1=$(date +%s.%N)
    local status
    status=$("$bin/planner-service" status --json -e "tcp/127.0.0.1:$port" --no-multicast-scouting --instance bench)
    kill "$planner" "$router" ${view:+"$view"} ${browser:+"$browser"} 2>/dev/null || true
    wait "$planner" "$router" 2>/dev/null || true
    python3 - "$1" "$c0" "$c1" "$t0" "$t1" "$status" <<'PY'
import json, sys
view, c0, c1, t0, t1, status = sys.argv[1], *map(float, sys.argv[2:6]), json.loads(sys.argv[6])
lat = status["replan_latency_ms"]
print(f"view={view} planner_cpu_s={c1-c0:.2f} wall_s={t1-t0:.1f} cpu_pct={(c1-c0)/(t1-t0)*100:.1f} "
      f"replans={status['replans']} replan_p50_ms={lat['p50']:.2f} replan_p99_ms={lat['p99']:.2f} samples={lat['samples']}")
PY
}

for i in $(seq "$REPEAT"); do
    one 0 >>"$work/lines"; tail -n 1 "$work/lines"
    one 1 >>"$work/lines"; tail -n 1 "$work/lines"
done
python3 - "$work/lines" <<'PY'
import sys, re
rows = [dict(kv.split("=") for kv in l.split()) for l in open(sys.argv[1]) if l.startswith("view=")]
for v in ("0", "1"):
    r = [x for x in rows if x["view"] == v]
    m = lambda k: sum(float(x[k]) for x in r) / len(r)
    print(f"mean view={v}: cpu_pct={m('cpu_pct'):.2f} planner_cpu_s={m('planner_cpu_s'):.2f} replan_p50_ms={m('replan_p50_ms'):.2f} replan_p99_ms={m('replan_p99_ms'):.2f} (n={len(r)})")
PY
