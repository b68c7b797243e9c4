#!/usr/bin/env bash
# The page under load: the synthetic fleet example (ROBOTS robots, OBSTACLES obstacles,
# states and obstacles at 10 Hz, a Replan per robot every 5 s) serving the view, and headless
# Chromium holding the page open SECONDS s; the page reports its own update rate (frames
# received per second over the last 3 s) and its draw time per frame (mean, p99, max over
# the last 200 draws) in #drawn.
#
#   view/bench/page_rate.sh                 # release example (builds it)
#   PROFILE=dev ROBOTS=40 OBSTACLES=50 SECONDS=10 view/bench/page_rate.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PROFILE=${PROFILE:-release}
ROBOTS=${ROBOTS:-40}
OBSTACLES=${OBSTACLES:-50}
SECONDS_OPEN=${SECONDS:-10}
CHROMIUM=${CHROMIUM:-chromium}
cargo build -q --profile "$PROFILE" -p nomopp-view --example synthetic_fleet
dir=$([ "$PROFILE" = dev ] && echo debug || echo "$PROFILE")
bin="${CARGO_TARGET_DIR:-target}/$dir/examples/synthetic_fleet"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
work=$(mktemp -d)
"$bin" --robots "$ROBOTS" --obstacles "$OBSTACLES" --http "127.0.0.1:$port" --seconds $((SECONDS_OPEN + 30)) >"$work/fleet.log" 2>&1 &
fleet=$!
trap 'kill $fleet 2>/dev/null || true; rm -rf "$work"' EXIT
for _ in $(seq 100); do curl -sf "http://127.0.0.1:$port/api/state" >/dev/null && break; sleep 0.1; done
"$CHROMIUM" --headless=new --no-sandbox --disable-gpu --hide-scrollbars --window-size=1400,900 \
    --user-data-dir="$work/profile" --dump-dom "http://127.0.0.1:$port/?hold=$((SECONDS_OPEN * 1000))" 2>/dev/null >"$work/dom.html"
grep -o '<div id="drawn"[^>]*>' "$work/dom.html" | tr ' ' '\n' | grep -E 'data-(robots|obstacles|frames|sse-hz|frame-ms-mean|frame-ms-p99|frame-ms-max|draws)='
