#!/bin/sh
# The independent ROS 2 peer against `planner-service serve --ros2 rmw-zenoh`.
#
# Makes a throwaway venv in /tmp (rosbags, eclipse-zenoh 1.10.2), starts the service on a
# free loopback port with multicast scouting off, runs ros2/tests/python/rosbags_peer.py
# against it and stops the service. Exit status: the peer's (0 when every check passed).
#
#   ros2/tests/python/run.sh [PATH_TO_planner-service]
# default binary: $CARGO_TARGET_DIR (or target)/debug/planner-service. Set NOMOPP_ROS2_VENV
# to reuse a venv.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../../.." && pwd)
bin=${1:-${CARGO_TARGET_DIR:-$repo/target}/debug/planner-service}
[ -x "$bin" ] || { echo "run.sh: no planner-service binary at $bin (cargo build -p planner-service)" >&2; exit 2; }
venv=${NOMOPP_ROS2_VENV:-$(mktemp -d /tmp/nomopp-ros2-venv.XXXXXX)}
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q "rosbags==0.11.*" "eclipse-zenoh==1.10.2"
fi
port=$("$venv/bin/python" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
log=$(mktemp /tmp/nomopp-ros2-serve.XXXXXX.log)
RUST_LOG=${RUST_LOG:-info,zenoh=warn} "$bin" serve --no-multicast-scouting -l "tcp/127.0.0.1:$port" \
    --prefix nomopp --instance ros2-peer-test --ros2 rmw-zenoh >"$log" 2>&1 &
serve=$!
cleanup() {
    kill "$serve" 2>/dev/null || true
    wait "$serve" 2>/dev/null || true
    [ -n "${NOMOPP_ROS2_VENV:-}" ] || rm -rf "$venv"
}
trap cleanup EXIT INT TERM
status=0
(cd "$here" && "$venv/bin/python" rosbags_peer.py --connect "tcp/127.0.0.1:$port" --naming-rs "$repo/ros2/src/naming.rs") || status=$?
if [ "$status" -ne 0 ]; then
    echo "--- planner-service serve log ($log) ---" >&2
    tail -n 40 "$log" >&2
fi
exit "$status"
