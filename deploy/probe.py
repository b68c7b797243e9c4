#!/usr/bin/env python3
"""A zenoh client on the host that deploy/fault-test.sh uses to look at a running deployment
through the router's published port (eclipse-zenoh 1.10.2, the project's Python client).

  probe.py plan -e tcp/127.0.0.1:7447 --map fleet [--expect-instance planner-b] [--timeout 120]
      Asks {p}/plan/probe for a plan on MAP (track: false) every 100 ms until one is
      answered; prints {"ok", "answered_unix_s", "plan_id", "tries"} as JSON. This is how
      "first plan after a cold start" and "first plan after a planner restart" are timed:
      the map comes only from the simulator's publisher, so an answer also shows that the
      planner got the map by itself. Exit 0 on a plan (from the expected instance), else 1.

  probe.py acl -e tls/localhost:7447 --secrets DIR
      Against the secured variant: a client without credentials, with a wrong password, or
      over plain TCP is refused; as `planner` a map put and as `sim` a Replan put are dropped
      by the router while the same puts as the right user arrive; a liveliness token
      declared by `sim` on {p}/alive/planner/* is not seen. Exit 0 only if all hold.
"""
import argparse
import json
import sys
import time

import zenoh

START = {"x": 1.5, "y": 2.6, "theta": 0.0}
GOAL = {"x": 16.0, "y": 2.6, "theta": 0.0}


def config(endpoint, ca=None, user=None, password=None):
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    if ca:
        c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(ca))
    if user is not None:
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return c


def open_retrying(conf_fn, deadline):
    """A session once the router accepts one (client mode fails at once while it is down)."""
    while True:
        try:
            return zenoh.open(conf_fn())
        except zenoh.ZError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def cmd_plan(args):
    deadline = time.monotonic() + args.timeout
    session = open_retrying(lambda: config(args.endpoint), deadline)
    body = json.dumps({"map_id": args.map, "start": START, "goal": GOAL, "planner": "hybrid_astar",
                       "time_limit_s": 2.0, "track": False}).encode()
    tries, last = 0, "no reply"
    try:
        while time.monotonic() < deadline:
            tries += 1
            for reply in session.get(f"{args.prefix}/plan/probe", payload=body,
                                     encoding=zenoh.Encoding.APPLICATION_JSON, timeout=3.0):
                if reply.ok is not None:
                    plan = json.loads(reply.ok.payload.to_bytes())
                    ok = plan["plan_id"].startswith(args.expect_instance + "-") if args.expect_instance else True
                    print(json.dumps({"ok": ok, "answered_unix_s": time.time(), "plan_id": plan["plan_id"],
                                      "tries": tries}))
                    return 0 if ok else 1
                last = json.loads(reply.err.payload.to_bytes()).get("code", "?")
            time.sleep(0.1)
    finally:
        session.close()
    print(json.dumps({"ok": False, "problem": f"no plan on {args.map} within {args.timeout} s (last: {last})",
                      "tries": tries}))
    return 1


def users(secrets):
    out = {}
    with open(f"{secrets}/users.txt") as f:
        for line in f:
            if ":" in line:
                u, p = line.strip().split(":", 1)
                out[u] = p
    return out


def refused(conf):
    try:
        s = zenoh.open(conf)
    except zenoh.ZError as e:
        return True, str(e).splitlines()[0][:160]
    s.close()
    return False, "session opened"


def delivered(sub, key, pub_session, payload, seconds):
    """Puts `payload` on `key` from `pub_session` every 100 ms for `seconds`; True as soon as
    `sub` receives that payload (earlier payloads left in its queue are skipped)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pub_session.put(key, payload)
        time.sleep(0.1)
        while (s := sub.try_recv()) is not None:
            if s.payload.to_bytes() == payload:
                return True
    return False


def cmd_acl(args):
    u = users(args.secrets)
    ca = f"{args.secrets}/ca.pem"
    deadline = time.monotonic() + args.timeout
    results = []

    def check(name, ok, detail=""):
        results.append({"check": name, "ok": bool(ok), "detail": detail})

    ok, why = refused(config(args.endpoint, ca))
    check("no credentials: refused", ok, why)
    ok, why = refused(config(args.endpoint, ca, "sim", "not-the-password"))
    check("wrong password: refused", ok, why)
    ok, why = refused(config(args.endpoint, ca, "intruder", "whatever"))
    check("unknown user: refused", ok, why)
    ok, why = refused(config(args.endpoint.replace("tls/", "tcp/", 1)))
    check("plain tcp: refused", ok, why)

    sim = open_retrying(lambda: config(args.endpoint, ca, "sim", u["sim"]), deadline)
    planner = open_retrying(lambda: config(args.endpoint, ca, "planner", u["planner"]), deadline)
    sim2 = open_retrying(lambda: config(args.endpoint, ca, "sim", u["sim"]), deadline)
    planner2 = open_retrying(lambda: config(args.endpoint, ca, "planner", u["planner"]), deadline)
    try:
        def tiny_map(n):
            return json.dumps({"width": 2, "height": 2, "resolution": 1.0, "origin": {"x": 0, "y": 0},
                               "data": [0, 0, 0, n]}).encode()
        key = f"{args.prefix}/maps/acl-probe"
        sub = planner2.declare_subscriber(key)
        # First an allowed put (it also shows the subscription is routed), then the denied
        # one for 2 s, then an allowed one again: the denial cannot be a slow route.
        check("map put as sim: delivered", delivered(sub, key, sim, tiny_map(0), 5.0))
        check("map put as planner: dropped", not delivered(sub, key, planner, tiny_map(100), 2.0))
        check("map put as sim, again: delivered", delivered(sub, key, sim, tiny_map(1), 5.0))
        sub.undeclare()

        def replan(rev):
            return json.dumps({"robot_id": "acl-probe", "plan_id": "acl-probe", "revision": rev, "action": "stop",
                               "reason": {"kind": "blocked"}, "from_index": 0, "rejoin_index": 0,
                               "subpath": [], "path": []}).encode()
        key = f"{args.prefix}/robots/acl-probe/replan"
        sub = sim2.declare_subscriber(key)
        check("replan put as planner: delivered", delivered(sub, key, planner, replan(1), 5.0))
        check("replan put as sim: dropped", not delivered(sub, key, sim, replan(2), 2.0))
        check("replan put as planner, again: delivered", delivered(sub, key, planner, replan(3), 5.0))
        sub.undeclare()
        # An impostor planner token, declared by the simulator's user.
        token = sim.liveliness().declare_token(f"{args.prefix}/alive/planner/impostor")
        time.sleep(1.0)
        seen = [str(r.ok.key_expr) for r in planner2.liveliness().get(f"{args.prefix}/alive/planner/*", timeout=2.0)
                if r.ok is not None]
        check("planner token declared as sim: not seen", not any(k.endswith("/impostor") for k in seen),
              f"tokens seen: {seen}")
        token.undeclare()
    finally:
        for s in (sim, planner, sim2, planner2):
            s.close()
    for r in results:
        print(("ok   " if r["ok"] else "FAIL ") + r["check"] + (f"  ({r['detail']})" if r["detail"] else ""))
    failed = [r for r in results if not r["ok"]]
    print(f"acl: {len(results) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("plan")
    p.add_argument("-e", "--endpoint", required=True)
    p.add_argument("--map", required=True)
    p.add_argument("--prefix", default="nomopp")
    p.add_argument("--expect-instance", default=None)
    p.add_argument("--timeout", type=float, default=120.0)
    a = sub.add_parser("acl")
    a.add_argument("-e", "--endpoint", required=True)
    a.add_argument("--secrets", required=True)
    a.add_argument("--prefix", default="nomopp")
    a.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args()
    return cmd_plan(args) if args.cmd == "plan" else cmd_acl(args)


if __name__ == "__main__":
    sys.exit(main())
