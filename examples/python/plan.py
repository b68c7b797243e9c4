#!/usr/bin/env python3
"""Plan a path with the nomopp planner service over Eclipse Zenoh (eclipse-zenoh 1.10.2).

What it does, in the order a real client should:
  1. opens a zenoh session (connecting with -e, multicast scouting off unless asked);
  2. declares a queryable on {p}/maps/{map_id} that answers with the map, so a planner
     that starts later (or missed the put) can still get it: the late-joiner design of
     docs/protocol.md;
  3. waits for a planner's liveliness token {p}/alive/planner/*;
  4. puts a small map (20 x 10 cells of 0.5 m, a wall with a gap) on {p}/maps/{map_id};
  5. sends a get on {p}/plan/{robot_id} with a PlanRequest, prints the plan summary;
  6. exits 0 only if a plan came back and it passes basic checks (starts at the start,
     ends near the goal, steps at most 2 * resolution, no pose on a blocked cell).

    pip install eclipse-zenoh==1.10.2
    python3 examples/python/plan.py -e tcp/127.0.0.1:7447
"""
import argparse
import json
import math
import sys
import time

import zenoh

WIDTH, HEIGHT, RES = 20, 10, 0.5


def make_map():
    """A 10 m x 5 m map with a wall at x in [4.5, 5.5) m, open only for y >= 4 m."""
    data = [0] * (WIDTH * HEIGHT)
    for cy in range(0, 8):
        for cx in (9, 10):
            data[cy * WIDTH + cx] = 100
    return {"width": WIDTH, "height": HEIGHT, "resolution": RES,
            "origin": {"x": 0.0, "y": 0.0}, "data": data}


def blocked(m, x, y):
    cx, cy = int(math.floor(x / RES)), int(math.floor(y / RES))
    if not (0 <= cx < WIDTH and 0 <= cy < HEIGHT):
        return True
    v = m["data"][cy * WIDTH + cx]
    return v >= 50 or v < 0


def check(plan, m, start, goal):
    """Basic checks of a PlanResponse; returns a list of problems (empty: fine)."""
    problems = []
    path = plan.get("path") or []
    if not path:
        return ["empty path"]
    if math.hypot(path[0]["x"] - start["x"], path[0]["y"] - start["y"]) > 1e-6:
        problems.append("path[0] is not the start")
    if math.hypot(path[-1]["x"] - goal["x"], path[-1]["y"] - goal["y"]) > 2 * RES:
        problems.append("last pose is not at the goal")
    for i, (a, b) in enumerate(zip(path, path[1:])):
        if math.hypot(b["x"] - a["x"], b["y"] - a["y"]) > 2 * RES + 1e-9:
            problems.append(f"poses {i} and {i + 1} are more than 2*resolution apart")
            break
    for i, p in enumerate(path):
        if blocked(m, p["x"], p["y"]):
            problems.append(f"pose {i} lies on a blocked cell")
            break
    return problems


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-e", "--connect", action="append", default=[], help="endpoint to connect to (repeatable)")
    ap.add_argument("-l", "--listen", action="append", default=[], help="endpoint to listen on (repeatable)")
    ap.add_argument("-m", "--mode", choices=["peer", "client"], default="peer")
    ap.add_argument("--multicast-scouting", action="store_true", help="keep zenoh multicast scouting on")
    ap.add_argument("--prefix", default="nomopp")
    ap.add_argument("--map-id", default="python_demo")
    ap.add_argument("--robot-id", default="py1")
    ap.add_argument("--planner", default="astar", choices=["astar", "hybrid_astar", "rrt", "rrt_star"])
    ap.add_argument("--wait", type=float, default=15.0, help="seconds to wait for a planner")
    args = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(args.mode))
    if args.connect:
        conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    if args.listen:
        conf.insert_json5("listen/endpoints", json.dumps(args.listen))
    if not args.multicast_scouting:
        conf.insert_json5("scouting/multicast/enabled", "false")

    m = make_map()
    map_bytes = json.dumps(m).encode()
    map_key = f"{args.prefix}/maps/{args.map_id}"
    start = {"x": 1.0, "y": 1.0, "theta": 0.0}
    goal = {"x": 9.0, "y": 1.0, "theta": 0.0}
    request = {"map_id": args.map_id, "start": start, "goal": goal, "planner": args.planner,
               "robot": {"radius": 0.2}, "time_limit_s": 2.0, "track": False}

    with zenoh.open(conf) as session:
        def answer_map(query):
            # Late joiners: a planner's get on {p}/maps/* is answered with our latest map.
            with query:
                query.reply(map_key, map_bytes, encoding=zenoh.Encoding.APPLICATION_JSON)

        queryable = session.declare_queryable(map_key, answer_map, complete=True)

        # Wait for a planner: its liveliness token. A get that matches no queryable returns no
        # reply at once, so asking before a planner is there would just fail.
        alive_key = f"{args.prefix}/alive/planner/*"
        deadline = time.monotonic() + args.wait
        planner = None
        while planner is None and time.monotonic() < deadline:
            for reply in session.liveliness().get(alive_key, timeout=1.0):
                if reply.ok is not None:
                    planner = str(reply.ok.key_expr)
            if planner is None:
                time.sleep(0.1)
        if planner is None:
            print(f"no planner token on {alive_key} within {args.wait} s", file=sys.stderr)
            return 2
        print(f"planner: {planner}")

        # Maps are state: block rather than drop under congestion (the default for puts).
        session.put(map_key, map_bytes, encoding=zenoh.Encoding.APPLICATION_JSON,
                    congestion_control=zenoh.CongestionControl.BLOCK)

        plan_key = f"{args.prefix}/plan/{args.robot_id}"
        t0 = time.monotonic()
        replies = session.get(plan_key, payload=json.dumps(request).encode(),
                              encoding=zenoh.Encoding.APPLICATION_JSON, timeout=15.0)
        status = 1
        got = False
        for reply in replies:
            got = True
            if reply.ok is not None:
                plan = json.loads(reply.ok.payload.to_bytes())
                rtt = time.monotonic() - t0
                print(f"plan {plan['plan_id']} for {plan['robot_id']} on {plan['map_id']} by {plan['planner']}: "
                      f"{len(plan['path'])} poses, length {plan['length']:.2f} m, "
                      f"planning {plan['planning_time_s'] * 1e3:.2f} ms, {plan['expansions']} expansions, "
                      f"round trip {rtt * 1e3:.2f} ms")
                problems = check(plan, m, start, goal)
                if problems:
                    print("invalid plan: " + "; ".join(problems), file=sys.stderr)
                else:
                    status = 0
            else:
                err = json.loads(reply.err.payload.to_bytes())
                print(f"planner error {err.get('code')}: {err.get('message')}", file=sys.stderr)
        if not got:
            print(f"no reply on {plan_key}", file=sys.stderr)
        queryable.undeclare()
        return status


if __name__ == "__main__":
    sys.exit(main())
