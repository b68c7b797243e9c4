#!/usr/bin/env bash
# How the cost of a fleet grows: the service's replan_latency bench (one process, real zenoh
# on loopback, robots and movers publishing at 10 Hz of wall time on the 50 x 40 m warehouse)
# at 10, 20, 40 and 80 tracked robots with 20 moving obstacles, for each coordination. Per
# row: the planning time of the tracked plans (p50 / p99) and the update-to-Replan latency
# at 10 Hz (p50 / p99), written to bench/fleet/out/scaling.csv.
#
#   bash bench/fleet/scaling.sh                      # about 12 min on 2 cores
#   ROBOTS="10 40" COORDINATIONS=reactive bash bench/fleet/scaling.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
robots=${ROBOTS:-"10 20 40 80"}
coordinations=${COORDINATIONS:-"reactive schedule"}
movers=${MOVERS:-20}
out=bench/fleet/out
mkdir -p "$out"
csv="$out/scaling.csv"
cargo bench -p nomopp-service --bench replan_latency --no-run
echo "coordination,robots_asked,robots_tracked,movers,plan_p50_ms,plan_p99_ms,updates_per_s,replans_per_s,replan_p50_ms,replan_p99_ms,all_p50_ms,all_p99_ms,load_1min" > "$csv"
for c in $coordinations; do
    for n in $robots; do
        log=$(mktemp /tmp/nomopp-scaling.XXXXXX)
        NOMOPP_BENCH_ONLY_10HZ=1 NOMOPP_BENCH_ROBOTS=$n NOMOPP_BENCH_OBSTACLES=$movers NOMOPP_BENCH_COORDINATION=$c \
            cargo bench -q -p nomopp-service --bench replan_latency 2>/dev/null | tee "$log"
        tracked=$(sed -n 's/^robots tracked: \([0-9]*\).*/\1/p' "$log")
        read -r p50 p99 < <(sed -n 's/^plan time.*p50 \([0-9.]*\) ms, p99 \([0-9.]*\) ms/\1 \2/p' "$log")
        # The 10 Hz row: obstacle Hz, updates/s, replans/s, rp p50, rp p99, dec p50, dec p99, all p50, all p99.
        read -r _ ups rps rp50 rp99 _ _ a50 a99 _ < <(awk '$1 == "10" {print}' "$log" | tail -1)
        echo "$c,$n,$tracked,$movers,$p50,$p99,$ups,$rps,$rp50,$rp99,$a50,$a99,$(cut -d' ' -f1 /proc/loadavg)" >> "$csv"
        rm -f "$log"
    done
done
column -s, -t < "$csv"
