#!/bin/sh
# The hiroz peer (ros2/peers/hiroz-peer) against `planner-service serve --ros2 rmw-zenoh`.
#
# Builds the peer (`cargo build --workspace --locked` in ros2/peers), picks a free loopback
# port, starts the peer first (it publishes /map TRANSIENT_LOCAL before the service exists),
# then the service listening on that port with multicast scouting off, waits for the peer
# and exits with its status (0 when every check passed).
#
#   ros2/tests/hiroz/run.sh [PATH_TO_planner-service]
# default binary: $CARGO_TARGET_DIR (or target)/debug/planner-service.
# NOMOPP_HIROZ_TARGET_DIR: the peer's target dir (default ros2/peers/target, shared with
#   the test bridge).
# NOMOPP_HIROZ_TEST_ROS2: the service's front, rmw-zenoh (default), bridge (the wrong
#   naming) or none (no front); the last two must make the peer fail.
# NOMOPP_HIROZ_TIMEOUT (s, default 20), NOMOPP_HIROZ_ROUNDS (default 20),
# NOMOPP_HIROZ_DOMAIN_ID (default 3): passed to the peer (and the domain to the service).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../../.." && pwd)
bin=${1:-${CARGO_TARGET_DIR:-$repo/target}/debug/planner-service}
[ -x "$bin" ] || { echo "run.sh: no planner-service binary at $bin (cargo build -p planner-service)" >&2; exit 2; }
peer_dir=$repo/ros2/peers
target=${NOMOPP_HIROZ_TARGET_DIR:-$peer_dir/target}
front=${NOMOPP_HIROZ_TEST_ROS2:-rmw-zenoh}
timeout_s=${NOMOPP_HIROZ_TIMEOUT:-20}
rounds=${NOMOPP_HIROZ_ROUNDS:-20}
domain=${NOMOPP_HIROZ_DOMAIN_ID:-3}
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

t_build=$(now)
# The whole peers' workspace (the test bridge too), as ros2/tests/bridge/run.sh builds it:
# the same features, so zenoh is built once for both (the bridge needs cmake and libclang-dev).
(cd "$peer_dir" && CARGO_TARGET_DIR=$target nice -n 19 cargo build --workspace --locked --quiet) \
    || { echo "run.sh: the peer does not build" >&2; exit 2; }
echo "time build: $(since "$t_build") s (cargo build --workspace --locked in ros2/peers, $target/debug)"
peer_bin=$target/debug/nomopp-hiroz-peer

port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
log=$(mktemp /tmp/nomopp-hiroz-serve.XXXXXX.log)
peer=
serve=
cleanup() {
    for p in $peer $serve; do kill "$p" 2>/dev/null || true; done
    for p in $peer $serve; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT
trap 'exit 130' INT TERM

case $front in
    none) ros2= ;;
    rmw-zenoh | bridge) ros2="--ros2 $front" ;;
    *) echo "run.sh: NOMOPP_HIROZ_TEST_ROS2 is rmw-zenoh, bridge or none" >&2; exit 2 ;;
esac

t_run=$(now)
# The peer first: its /map goes out while nothing listens on the port yet; the service starts
# once the peer says it has published.
peer_out=$(mktemp /tmp/nomopp-hiroz-peer.XXXXXX.out)
RUST_LOG=${RUST_LOG:-error} "$peer_bin" --endpoint "tcp/127.0.0.1:$port" --domain-id "$domain" \
    --timeout "$timeout_s" --rounds "$rounds" >"$peer_out" 2>&1 &
peer=$!
deadline=$(awk -v t="$(now)" -v d="$timeout_s" 'BEGIN { printf "%d", t + d }')
until grep -q '/map published' "$peer_out"; do
    if ! kill -0 "$peer" 2>/dev/null || [ "$(date +%s)" -ge "$deadline" ]; then
        cat "$peer_out"; echo "run.sh: the peer did not publish /map" >&2; exit 1
    fi
    sleep 0.1
done
# shellcheck disable=SC2086 # $ros2 is two words or none
RUST_LOG=${RUST_LOG:-info,zenoh=warn} "$bin" serve --no-multicast-scouting -l "tcp/127.0.0.1:$port" \
    --prefix nomopp --instance hiroz-peer-test $ros2 --ros-domain-id "$domain" >"$log" 2>&1 &
serve=$!
status=0
wait "$peer" || status=$?
peer=
cat "$peer_out"
echo "time run: $(since "$t_run") s (front: $front)"
if [ "$status" -ne 0 ]; then
    echo "--- planner-service serve log ($log) ---" >&2
    tail -n 40 "$log" >&2
fi
exit "$status"
