#!/usr/bin/env bash
# Soak test of one release `planner-service serve` on loopback.
#
# For SOAK_MINUTES (default 30) it keeps two simulators busy against the one service:
#   - the `fleet` scenario (10 robots) run after run (`--speedup 20`): plan queries, robot
#     states, tracked plans and Replans;
#   - a one-robot `complex-maze` run after run (robot renamed `churn1`): its obstacles are
#     put while the run lasts and deleted when it ends, so obstacles come and go all along.
# Every 30 s it samples the service's resident memory (VmRSS) and thread count from
# /proc/PID/status and the allocator's heap in use and free from `planner-service status
# --json` (field memory); every 60 s the Replan latency p99 (field replan_latency_ms.p99).
# It writes a CSV and prints, with bench/longrun/soak_summary.py, the growth after warm-up
# (SOAK_WARMUP_MIN, default 2 min): the mean of the first and of the last SOAK_WINDOW_MIN
# minutes (default 5) after it, the mean per window from the start (where the warm-up ends
# can be seen), the first and last sample, the maximum, a least-squares slope in MB per
# hour, and the heap in use and free.
#
# Env: SOAK_MINUTES, SOAK_WARMUP_MIN, SOAK_OUT (folder, default bench/longrun/out),
# SOAK_PORT (default a free one), SOAK_NO_BUILD=1 (use the binaries already built),
# CARGO_TARGET_DIR (where the release binaries are), SOAK_SERVE_ARGS (more `serve` flags,
# e.g. "--malloc-trim-s 0" to soak without heap trims). Only loopback traffic; every loop is
# bounded by the deadline and everything started is stopped at the end.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
MINUTES=${SOAK_MINUTES:-30}
WARMUP_MIN=${SOAK_WARMUP_MIN:-2}
OUT=${SOAK_OUT:-$ROOT/bench/longrun/out}
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
BIN=$TARGET/release
mkdir -p "$OUT"
if [ "${SOAK_NO_BUILD:-0}" != 1 ]; then
  (cd "$ROOT" && cargo build --release -p planner-service -p sim-client --bins)
fi
PS=$BIN/planner-service
SIM=$BIN/sim-client
PORT=${SOAK_PORT:-$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')}
EP=tcp/127.0.0.1:$PORT
PREFIX=soak$$
STAMP=$(date -u +%Y%m%dT%H%M%SZ)
CSV=$OUT/soak-$STAMP.csv
LOG=$OUT/soak-$STAMP.log
ZEN=(-e "$EP" --no-multicast-scouting --prefix "$PREFIX")

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  if [ -n "${SERVE:-}" ]; then kill -TERM "$SERVE" 2>/dev/null || true; wait "$SERVE" 2>/dev/null || true; fi
}
trap cleanup EXIT

# shellcheck disable=SC2086 # SOAK_SERVE_ARGS is a list of flags
"$PS" serve -l "$EP" --no-multicast-scouting --prefix "$PREFIX" --instance soak ${SOAK_SERVE_ARGS:-} >"$LOG" 2>&1 &
SERVE=$!
for _ in $(seq 1 100); do
  "$PS" health "${ZEN[@]}" --timeout-s 1 >/dev/null 2>&1 && break
  sleep 0.2
done
"$PS" health "${ZEN[@]}" --timeout-s 5 >/dev/null

START=$(date +%s)
END=$((START + MINUTES * 60))
"$SIM" show complex-maze | sed 's/"r1"/"churn1"/' >"$OUT/churn-$STAMP.json"

sim_loop() { # scenario, seed base, label
  local i=0
  while [ "$(date +%s)" -lt "$END" ]; do
    timeout $((END - $(date +%s) + 30)) "$SIM" run --scenario "$1" "${ZEN[@]}" --speedup 20 --no-progress \
      --seed $(( $2 + i )) --planner-wait-s 20 >>"$OUT/sim-$3-$STAMP.log" 2>&1 || true
    i=$((i + 1))
  done
  echo "$3 runs: $i" >>"$OUT/sim-$3-$STAMP.log"
}
sim_loop fleet 1 fleet & pids+=($!)
sim_loop "$OUT/churn-$STAMP.json" 1000 churn & pids+=($!)

echo "t_s,rss_kb,threads,replan_p99_ms,heap_in_use_kb,heap_free_kb" >"$CSV"
n=0
while [ "$(date +%s)" -lt "$END" ]; do
  t=$(( $(date +%s) - START ))
  rss=$(awk '/^VmRSS:/ {print $2}' /proc/$SERVE/status)
  thr=$(awk '/^Threads:/ {print $2}' /proc/$SERVE/status)
  # The status: Replan p99 (kept for every other sample, one a minute) and the allocator's
  # heap in use and free (a leak grows the first, memory kept after a burst the second).
  read -r p99 heap_use heap_free < <("$PS" status "${ZEN[@]}" --timeout-s 5 --json 2>/dev/null | python3 -c '
import json, sys
s = json.loads(sys.stdin.readline())
m = s.get("memory") or {}
kb = lambda k: str(m[k] // 1024) if k in m else "-"
print(s["replan_latency_ms"]["p99"], kb("heap_in_use_bytes"), kb("heap_free_bytes"))' 2>/dev/null || echo "- - -")
  [ $((n % 2)) -eq 0 ] && [ "$p99" != "-" ] || p99=""
  [ "$heap_use" != "-" ] || heap_use=""
  [ "$heap_free" != "-" ] || heap_free=""
  echo "$t,$rss,$thr,$p99,$heap_use,$heap_free" | tee -a "$CSV"
  n=$((n + 1))
  sleep $(( START + n * 30 - $(date +%s) > 0 ? START + n * 30 - $(date +%s) : 0 ))
done
for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
wait "${pids[@]}" 2>/dev/null || true
pids=()

python3 "$ROOT/bench/longrun/soak_summary.py" "$CSV" "$WARMUP_MIN" "${SOAK_WINDOW_MIN:-5}"
fleet_runs=$(grep -c "^scenario fleet" "$OUT/sim-fleet-$STAMP.log" || true)
churn_runs=$(grep -c "^scenario complex-maze" "$OUT/sim-churn-$STAMP.log" || true)
echo "fleet runs: $fleet_runs, churn runs: $churn_runs; CSV: $CSV"
