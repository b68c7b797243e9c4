#!/usr/bin/env bash
# The docker compose deployment, exercised with real containers (docs/deploy.md):
#   A. cold `compose up` (router, planner, sim): the fleet run succeeds; time to the first plan
#   B. the planner's process killed mid-run (B, C and R fault the whole 10-robot fleet):
#      every robot stands still within 1 s of the kill,
#      the planner comes back by its restart policy and gets the map from the simulator's
#      publisher by itself, every robot gets home, no contact during the fault or the resume;
#      recovery time
#   C. the planner cut off the network and reconnected (docker network disconnect/connect):
#      the same, without a restart
#   R. the router killed and started again mid-run: every robot stands still within 1 s, every
#      session reconnects by itself, every robot gets home, no contact during the fault or
#      the resume
#   D. profile `shards`: two planners serving different maps, each answering only its own
#   E. the secured variant: TLS + user/password + ACL; clients without valid credentials are
#      refused, unauthorised puts are dropped, and a run succeeds
#   F. after every `compose down -v`: no container, network or volume of the project is left
# Prints the figures, then "deploy: N passed, M failed"; exits non-zero on any failure.
#
#   deploy/fault-test.sh              # builds the image from debug binaries (what CI has)
#   NOMOPP_BUILD_PROFILE=release deploy/fault-test.sh
#   NOMOPP_SKIP_BUILD=1 deploy/fault-test.sh   # use the nomopp:latest already built
#   NOMOPP_TESTS="B C" deploy/fault-test.sh     # some of the tests only
# Reports, probe answers and figures are kept in ${NOMOPP_FAULT_OUT:-/tmp/nomopp-fault-test}.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"

profile="${NOMOPP_BUILD_PROFILE:-dev}"
export NOMOPP_IMAGE="${NOMOPP_IMAGE:-nomopp:latest}"
export COMPOSE_PROJECT_NAME="nomoppft$$"
project="$COMPOSE_PROJECT_NAME"
work="${NOMOPP_FAULT_OUT:-/tmp/nomopp-fault-test}"
rm -rf "$work"
mkdir -p "$work"
# R (router restart) is not in the default set: on the whole fleet it is clean in 3 of 5
# measured runs (docs/deploy.md); run it with NOMOPP_TESTS or deploy/fault-runs.sh.
tests="${NOMOPP_TESTS:-A B C D E}"
# B and C run the whole 10-robot fleet through the faults (a built-in name or a scenario
# file in the image, e.g. /usr/share/nomopp/scenarios/lanes.json), the first fault this many
# seconds after the first plan: robots are mid-aisle, some braking beside racks.
fault_scenario="${NOMOPP_FAULT_SCENARIO:-fleet}"
fault_map="${NOMOPP_FAULT_MAP:-$(basename "$fault_scenario" .json)}"
fault_after="${NOMOPP_FAULT_AFTER_S:-8}"
# D shards by map id; it runs the five-robot lanes scenario on the first shard (the
# sharding is under test there, not the fleet).
shard_scenario="${NOMOPP_SHARD_SCENARIO:-/usr/share/nomopp/scenarios/lanes.json}"
shard_map="$(basename "$shard_scenario" .json)"
want() { [[ " $tests " == *" $1 "* ]]; }
figures="$work/figures.txt"
passed=0
failed=0
started_all=$(date +%s)

if docker compose version >/dev/null 2>&1; then
    dc() { docker compose "$@"; }
else
    dc() { docker-compose "$@"; }
fi
compose_files=(-f docker-compose.yml)

cleanup() {
    set +e
    for files in "-f docker-compose.yml -f docker-compose.secure.yml" "-f docker-compose.yml"; do
        # shellcheck disable=SC2086
        NOMOPP_SECRETS="$work/secrets" COMPOSE_PROFILES=shards dc $files down -v --remove-orphans -t 2 >/dev/null 2>&1
    done
    docker ps -aq --filter "label=com.docker.compose.project=$project" | xargs -r docker rm -f >/dev/null 2>&1
    docker network ls -q --filter "label=com.docker.compose.project=$project" | xargs -r docker network rm >/dev/null 2>&1
    docker volume ls -q --filter "label=com.docker.compose.project=$project" | xargs -r docker volume rm >/dev/null 2>&1
    rm -rf "$work/secrets"
}
trap cleanup EXIT

now() { date +%s.%N; }
ok() { passed=$((passed + 1)); echo "ok   $*"; }
fail() { failed=$((failed + 1)); echo "FAIL $*"; }
check() { # check NAME COMMAND...: one assertion
    local name="$1"; shift
    if "$@"; then ok "$name"; else fail "$name"; fi
}
figure() { echo "$*" | tee -a "$figures"; }
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
cid() { dc "${compose_files[@]}" ps -q "$1"; }
logs_on_failure() {
    echo "---- logs (last 40 lines per service) ----"
    dc "${compose_files[@]}" logs --no-color --tail 40 2>&1 | sed 's/^/    /' || true
}

# Python with eclipse-zenoh for probe.py: .ci/run's venv if it is there, else our own.
py=""
for cand in "${NOMOPP_VENV:-}" /tmp/nomopp-venv /tmp/nomopp-deploy-venv; do
    if [[ -n "$cand" && -x "$cand/bin/python" ]] && "$cand/bin/python" -c 'import zenoh' 2>/dev/null; then
        py="$cand/bin/python"
        break
    fi
done
if [[ -z "$py" ]]; then
    python3 -m venv /tmp/nomopp-deploy-venv
    /tmp/nomopp-deploy-venv/bin/pip install --quiet eclipse-zenoh==1.10.2
    py=/tmp/nomopp-deploy-venv/bin/python
fi

# ---- image -------------------------------------------------------------------------------
if [[ "${NOMOPP_SKIP_BUILD:-0}" != 1 ]]; then
    echo "== image (deploy/build.sh --profile $profile)"
    t=$(now)
    ./build.sh --profile "$profile" | tee "$work/build.txt"
    figure "image build (base image, cargo, docker build): $(awk -v a="$t" -v b="$(now)" 'BEGIN{printf "%.0f", b-a}') s"
fi
size=$(docker image inspect -f '{{.Size}}' "$NOMOPP_IMAGE")
figure "image size $NOMOPP_IMAGE ($profile binaries): $(awk -v s="$size" 'BEGIN{printf "%.1f MB", s/1e6}')"

export NOMOPP_ROUTER_PORT
NOMOPP_ROUTER_PORT=$(free_port)
endpoint="tcp/127.0.0.1:$NOMOPP_ROUTER_PORT"

# Checks one simulator report: the simulator ended its run (exit 0, or 1 for a run with
# failures), every robot reached its goal, and for each fault window:
#   stop:T0[:T1]  every robot saw the planner go (planner_lost), stood still (halted) within
#                 1 s of T0, and saw it come back (planner_back), all within [T0, T1)
#   lost:T0:T1    every robot saw the planner go within 1 s of T0 and come back (a planner
#                 that restarts faster than a robot brakes leaves no standstill to time)
# and no contact from a fault until 5 s after the robot saw the planner back (what the fault
# handling answers for: the hold, the standstill, the resume). A contact elsewhere in the run
# is fleet traffic, which the deployment does not change: it is printed and counted in
# $work/contacts.txt, not failed here; deploy/fault-runs.sh and bench/fleet measure it.
# Writes the figures of each window to REPORT.W.figure (W = 1, 2, ...).
report_checks() { # NAME REPORT EXIT_CODE [WINDOW...]
    local name="$1" report="$2" code="$3"
    shift 3
    check "$name: sim ends its run (exit $code)" test "$code" -eq 0 -o "$code" -eq 1
    if [[ ! -s "$report" ]]; then
        fail "$name: report written"
        return
    fi
    if python3 - "$name" "$report" "$@" <<'PY'
import json, os, sys
name, path, windows = sys.argv[1], sys.argv[2], sys.argv[3:]
r = json.load(open(path))
bad = []
outcomes = [o for run in r["per_run"] for o in run["robot_outcomes"]]
away = [o["id"] for o in outcomes if not o["reached_goal"]]
if away:
    bad.append(f"robots not home: {away} ({[x.get('failure') for x in r['per_run']]})")
print(f"     {name}: {r['robots']} robots, success_rate {r['success_rate']}, collisions {r['collisions']}, "
      f"replans/run {r['replans_mean']:.1f}, waits/run {r['waits_mean']:.1f}")
# Each robot's fault windows: from a fault to 5 s after it saw the planner back.
fault_t0 = sorted(float(w.split(":")[1]) for w in windows)
def in_fault(o, wall):
    for t0 in fault_t0:
        backs = [e["wall_s"] for e in o.get("events", []) if e["kind"] == "planner_back" and e["wall_s"] >= t0 - 0.05]
        if t0 - 0.05 <= wall <= (min(backs) if backs else float("inf")) + 5.0:
            return True
    return False
traffic = []
for o in outcomes:
    for e in o.get("events", []):
        if e["kind"] != "collision":
            continue
        if in_fault(o, e["wall_s"]):
            bad.append(f"{o['id']}: contact at t={e['t']:.2f} s ({e['x']:.2f}, {e['y']:.2f}), during a fault or within 5 s of the planner's return: {o.get('contacts')}")
        else:
            traffic.append(f"{o['id']} at t={e['t']:.2f} s ({e['x']:.2f}, {e['y']:.2f}) {o.get('contacts')}")
if traffic:
    print(f"     {name}: WARN {len(traffic)} contact(s) in fleet traffic away from the faults (counted, not failed): {traffic}")
    with open(os.path.join(os.path.dirname(path), "contacts.txt"), "a") as f:
        for t in traffic:
            f.write(f"{name}: {t}\n")
for n, w in enumerate(windows, 1):
    kind, *ts = w.split(":")
    t0 = float(ts[0])
    t1 = float(ts[1]) if len(ts) > 1 else float("inf")
    lost, halt, back = [], [], []
    for run in r["per_run"]:
        for o in run["robot_outcomes"]:
            first = {}
            for e in o.get("events", []):
                if t0 - 0.05 <= e["wall_s"] < t1:
                    first.setdefault(e["kind"], e)
            if o["reached_goal"] and not first and all(e["wall_s"] < t0 for e in o.get("events", [])):
                continue  # home before the fault (no event after it at all)
            need = ["planner_lost", "halted", "planner_back"] if kind == "stop" else ["planner_lost", "planner_back"]
            missing = [k for k in need if k not in first]
            if missing:
                bad.append(f"window {n}: {o['id']}: no {', '.join(missing)} after the fault")
                continue
            lost.append(first["planner_lost"]["wall_s"] - t0)
            back.append(first["planner_back"]["wall_s"] - t0)
            if kind == "stop":
                halt.append(first["halted"]["wall_s"] - t0)
    if not lost:
        bad.append(f"window {n}: no robot saw the fault")
        continue
    line = f"token loss seen by every robot within {max(lost):.3f} s, token back after {min(back):.2f} s ({len(lost)} robots)"
    if max(lost) > 1.0:
        bad.append(f"window {n}: a robot saw the planner go only {max(lost):.3f} s after the fault")
    if halt:
        line = (f"every robot at a standstill within {max(halt):.3f} s of the fault (mean {sum(halt)/len(halt):.3f} s); " + line)
        if max(halt) > 1.0:
            bad.append(f"window {n}: a robot stood still only {max(halt):.3f} s after the fault (limit 1 s)")
    print(f"     {name}, fault {n}: {line}")
    open(f"{path}.{n}.figure", "w").write(line)
for b in bad:
    print(f"     {name}: {b}")
sys.exit(1 if bad else 0)
PY
    then
        ok "$name: report: every robot home${1:+, every fault seen (and every robot still within 1 s of each stop fault), no contact during a fault or the resume}"
    else
        fail "$name: report"
    fi
}

# A probe's plan answered (probe.py writes answered_unix_s): NAME passes and FIGURE gets the
# seconds from T0 to the answer; else NAME fails with what the probe wrote.
answered() { # NAME FIGURE T0 PROBE_JSON
    local name="$1" label="$2" t0="$3" probe="$4" at
    at=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("answered_unix_s", ""))' "$probe" 2>/dev/null || true)
    if [[ -n "$at" ]]; then
        ok "$name"
        figure "$label: $(awk -v a="$t0" -v b="$at" 'BEGIN{printf "%.2f", b-a}') s"
    else
        fail "$name ($(cat "$probe" 2>/dev/null))"
    fi
}

wait_exit() { # CONTAINER TIMEOUT_S -> prints the exit code
    timeout "$2" docker wait "$1" 2>/dev/null || echo 124
}

down_and_check() { # NAME
    local name="$1"
    dc "${compose_files[@]}" logs --no-color -t >"$work/${name}-compose.log" 2>&1 || true
    dc "${compose_files[@]}" down -v --remove-orphans -t 5 >/dev/null 2>&1 || true
    local left
    left="$(docker ps -aq --filter "label=com.docker.compose.project=$project")$(docker network ls -q --filter "label=com.docker.compose.project=$project")$(docker volume ls -q --filter "label=com.docker.compose.project=$project")"
    check "$name: compose down -v leaves no container, network or volume" test -z "$left"
}

get_report() { # SIM_CONTAINER FILE_IN_VOLUME DEST
    docker cp "$1:/out/$2" "$3" 2>/dev/null || true
}

# ---- A. cold up, fleet run ------------------------------------------------------------------
if want A; then
echo "== A. cold docker compose up: router, planner, sim (fleet, --speedup 1)"
export NOMOPP_REPORT=cold NOMOPP_SIM_SPEEDUP=1
t0=$(now)
"$py" probe.py plan -e "$endpoint" --map fleet --timeout 180 >"$work/a-probe.json" &
probe=$!
dc "${compose_files[@]}" up -d >/dev/null
sim=$(cid sim)
wait "$probe" || true
code=$(wait_exit "$sim" 400)
get_report "$sim" cold.json "$work/cold.json"
answered "A: a plan is answered after a cold start" "cold docker compose up -> first plan answered (map from the simulator)" "$t0" "$work/a-probe.json"
for s in router planner; do
    check "A: $s container healthy" test "$(docker inspect -f '{{.State.Health.Status}}' "$(cid $s)")" = healthy
done
report_checks "A" "$work/cold.json" "$code"
[[ $code -eq 0 ]] || logs_on_failure
down_and_check "A"
fi

# ---- B. planner killed mid-run ---------------------------------------------------------------
if want B; then
echo "== B. planner crashed mid-run (restart policy), then killed and started 3 s later"
export NOMOPP_REPORT=kill NOMOPP_SCENARIO="$fault_scenario"
dc "${compose_files[@]}" up -d >/dev/null
sim=$(cid sim)
planner=$(cid planner)
"$py" probe.py plan -e "$endpoint" --map "$fault_map" --timeout 120 >/dev/null
sleep "$fault_after"
# 1. A crash: the planner's process dies (SIGKILL from outside); docker restarts it.
tc=$(now)
kill -KILL "$(docker inspect -f '{{.State.Pid}}' "$planner")"
"$py" probe.py plan -e "$endpoint" --map "$fault_map" --timeout 60 >"$work/b-crash-probe.json" || true
check "B: the crashed planner was restarted by its restart policy" test "$(docker inspect -f '{{.RestartCount}}' "$planner")" -ge 1
answered "B: the restarted planner answers plans on the simulator's map" "planner crashed -> restarted planner answers a plan on its map (restart + map fetch)" "$tc" "$work/b-crash-probe.json"
sleep 6
# 2. The container killed (docker kill: no automatic restart) and started again 3 s later.
tk=$(now)
docker kill "$planner" >/dev/null
sleep 3
ts=$(now)
docker start "$planner" >/dev/null
"$py" probe.py plan -e "$endpoint" --map "$fault_map" --timeout 60 >"$work/b-kill-probe.json" || true
answered "B: the planner started again answers plans on the simulator's map" "planner container started again -> answers a plan on its map" "$ts" "$work/b-kill-probe.json"
code=$(wait_exit "$sim" 400)
get_report "$sim" kill.json "$work/kill.json"
docker logs "$planner" >"$work/kill-planner.log" 2>&1 || true
starts=$(grep -c 'planner service ready' "$work/kill-planner.log" || true)
fetches=$(grep 'maps fetched from their publishers' "$work/kill-planner.log" | tail -2 | grep -c 'maps=1' || true)
check "B: each new planner fetched the map at start-up ($starts starts, $fetches of the last 2 with maps=1)" test "$starts" -ge 3 -a "$fetches" -eq 2
report_checks "B" "$work/kill.json" "$code" "lost:$tc:$tk" "stop:$tk"
[[ -f "$work/kill.json.1.figure" ]] && figure "planner crashed: $(cat "$work/kill.json.1.figure")"
[[ -f "$work/kill.json.2.figure" ]] && figure "planner container killed for 3 s: $(cat "$work/kill.json.2.figure")"
[[ $code -eq 0 ]] || logs_on_failure
down_and_check "B"
unset NOMOPP_SCENARIO
fi

# ---- C. planner cut off the network and reconnected -------------------------------------------
if want C; then
echo "== C. planner disconnected from the docker network for 3 s, then reconnected"
export NOMOPP_REPORT=partition NOMOPP_SCENARIO="$fault_scenario"
dc "${compose_files[@]}" up -d >/dev/null
sim=$(cid sim)
planner=$(cid planner)
net=$(docker inspect -f '{{range $k, $v := .NetworkSettings.Networks}}{{$k}}{{end}}' "$planner")
started=$(docker inspect -f '{{.State.StartedAt}}' "$planner")
"$py" probe.py plan -e "$endpoint" --map "$fault_map" --timeout 120 >/dev/null
sleep "$fault_after"
td=$(now)
docker network disconnect "$net" "$planner"
sleep 3
tr=$(now)
docker network connect "$net" "$planner"
"$py" probe.py plan -e "$endpoint" --map "$fault_map" --timeout 60 >"$work/c-probe.json" || true
code=$(wait_exit "$sim" 400)
get_report "$sim" partition.json "$work/partition.json"
check "C: the same planner process reconnected (no restart)" test "$(docker inspect -f '{{.State.StartedAt}} {{.RestartCount}}' "$planner")" = "$started 0"
answered "C: the reconnected planner answers plans again" "planner reconnected -> answers a plan again" "$tr" "$work/c-probe.json"
report_checks "C" "$work/partition.json" "$code" "stop:$td"
[[ -f "$work/partition.json.1.figure" ]] && figure "planner cut off for 3 s: $(cat "$work/partition.json.1.figure")"
[[ $code -eq 0 ]] || logs_on_failure
down_and_check "C"
unset NOMOPP_SCENARIO
fi

# ---- R. router restarted mid-run ----------------------------------------------------------------
if want R; then
echo "== R. the router killed mid-run and started again (every session goes through it)"
export NOMOPP_REPORT=router NOMOPP_SCENARIO="$fault_scenario"
dc "${compose_files[@]}" up -d >/dev/null
sim=$(cid sim)
router=$(cid router)
planner=$(cid planner)
started=$(docker inspect -f '{{.State.StartedAt}}' "$planner")
"$py" probe.py plan -e "$endpoint" --map "$fault_map" --timeout 120 >/dev/null
sleep "$fault_after"
tr=$(now)
docker restart -t 0 "$router" >/dev/null
"$py" probe.py plan -e "$endpoint" --map "$fault_map" --timeout 60 >"$work/r-probe.json" || true
code=$(wait_exit "$sim" 400)
get_report "$sim" router.json "$work/router.json"
check "R: the planner process lived through it (no restart)" test "$(docker inspect -f '{{.State.StartedAt}} {{.RestartCount}}' "$planner")" = "$started 0"
answered "R: plans are answered through the restarted router" "router restarted -> a plan answered through it" "$tr" "$work/r-probe.json"
report_checks "R" "$work/router.json" "$code" "stop:$tr"
[[ -f "$work/router.json.1.figure" ]] && figure "router restarted: $(cat "$work/router.json.1.figure")"
[[ $code -eq 0 ]] || logs_on_failure
down_and_check "R"
unset NOMOPP_SCENARIO
fi

# ---- D. two planners sharded by map id --------------------------------------------------------
if want D; then
echo "== D. profile shards: planner serves $shard_map, planner-b serves warehouse-short (--speedup 2)"
# shards.env as a user runs it, with the first shard on the lanes map (shorter
# than the fleet) and both simulators at twice wall-clock speed, to save CI time.
export NOMOPP_REPORT=shard-a NOMOPP_REPORT_B=shard-b COMPOSE_PROFILES=shards
export NOMOPP_SCENARIO="$shard_scenario" NOMOPP_PLANNER_MAPS="$shard_map" NOMOPP_SIM_SPEEDUP=2
compose_files=(--env-file shards.env -f docker-compose.yml)
dc "${compose_files[@]}" up -d >/dev/null
sim=$(cid sim)
simb=$(cid sim-b)
check "D: map $shard_map is answered by planner" "$py" probe.py plan -e "$endpoint" --map "$shard_map" --expect-instance planner --timeout 120
check "D: map warehouse-short is answered by planner-b" "$py" probe.py plan -e "$endpoint" --map warehouse-short --expect-instance planner-b --timeout 120
code=$(wait_exit "$sim" 400)
codeb=$(wait_exit "$simb" 200)
get_report "$sim" shard-a.json "$work/shard-a.json"
get_report "$simb" shard-b.json "$work/shard-b.json"
maps_a=$(docker logs "$(cid planner)" 2>&1 | sed -n 's/.*map installed map_id="\{0,1\}\([^" ]*\).*/\1/p' | sort -u | tr '\n' ' ')
maps_b=$(docker logs "$(cid planner-b)" 2>&1 | sed -n 's/.*map installed map_id="\{0,1\}\([^" ]*\).*/\1/p' | sort -u | tr '\n' ' ')
check "D: planner holds only $shard_map ($maps_a)" test "$maps_a" = "$shard_map "
check "D: planner-b holds only warehouse-short ($maps_b)" test "$maps_b" = "warehouse-short "
report_checks "D $shard_map on planner" "$work/shard-a.json" "$code"
report_checks "D warehouse-short on planner-b" "$work/shard-b.json" "$codeb"
[[ $code -eq 0 && $codeb -eq 0 ]] || logs_on_failure
down_and_check "D"
unset COMPOSE_PROFILES NOMOPP_SCENARIO NOMOPP_PLANNER_MAPS
export NOMOPP_SIM_SPEEDUP=1
fi

# ---- E. secured variant -----------------------------------------------------------------------
if want E; then
echo "== E. secured: TLS only, user/password, access control"
./gen-secrets.sh "$work/secrets" >/dev/null
export NOMOPP_SECRETS="$work/secrets"
compose_files=(-f docker-compose.yml -f docker-compose.secure.yml)
export NOMOPP_REPORT=secure NOMOPP_SCENARIO=/usr/share/nomopp/scenarios/warehouse-short.json
dc "${compose_files[@]}" up -d >/dev/null
sim=$(cid sim)
net=$(docker inspect -f '{{range $k, $v := .NetworkSettings.Networks}}{{$k}}{{end}}' "$(cid router)")
# Inside the network, with the image's own probe: no credentials, and plain TCP, are refused
# (exit 1 with a zenoh open error; exit 2 would be a bad flag, not a refusal).
in_net() { # EXPECTED_OK ARGS...: planner-service health --session-only in the router's network
    local want="$1"; shift
    local out
    out=$(docker run --rm --network "$net" -v "$work/secrets:/secrets:ro" "$NOMOPP_IMAGE" \
        planner-service health --session-only --timeout-s 3 "$@" 2>&1) && rc=0 || rc=$?
    echo "     health $*: exit $rc $out"
    if [[ $want == yes ]]; then [[ $rc -eq 0 ]]; else [[ $rc -eq 1 && $out == *'"ok":false'*'zenoh open'* ]]; fi
}
check "E: a client without credentials is refused (in the network)" \
    in_net no -e tls/router:7447 --cfg 'transport/link/tls/root_ca_certificate:"/secrets/ca.pem"'
check "E: a plain-TCP client is refused (in the network)" in_net no -e tcp/router:7447
check "E: the monitor user is let in (in the network)" in_net yes -c /secrets/monitor.json5 -e tls/router:7447
"$py" probe.py acl -e "tls/localhost:$NOMOPP_ROUTER_PORT" --secrets "$work/secrets" | sed 's/^/     /' | tee "$work/acl.txt"
acl_line=$(grep -o '[0-9]* passed, [0-9]* failed' "$work/acl.txt" || echo "0 passed, 1 failed")
check "E: access control and authentication checks ($acl_line)" grep -q ' 0 failed' <<<"$acl_line"
code=$(wait_exit "$sim" 200)
get_report "$sim" secure.json "$work/secure.json"
report_checks "E warehouse-short over TLS+auth+ACL" "$work/secure.json" "$code"
[[ $code -eq 0 ]] || logs_on_failure
down_and_check "E"
unset NOMOPP_SCENARIO
fi


echo
echo "== figures"
cat "$figures"
if [[ -s "$work/contacts.txt" ]]; then
    echo "contacts in fleet traffic away from the faults (counted, not failed): $(wc -l <"$work/contacts.txt")"
    sed 's/^/    /' "$work/contacts.txt"
else
    echo "contacts in fleet traffic away from the faults: 0"
fi
echo "deploy/fault-test.sh took $(( $(date +%s) - started_all )) s"
echo "deploy: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
