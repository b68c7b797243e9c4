#!/usr/bin/env python3
"""Contacts of repeated samples of the same fleet runs (bench/fleet/samples.sh).

Per Simulator report (one sample): contacts with robots, obstacles and walls, robots
home, runs without any contact; then the mean, least and most over the samples. Contacts are
counted as the simulator counts them (its `collisions`): a touch of two robots counts once
for each of them. The split by kind is taken from each robot's `contacts` list (at most 16
per robot are listed)."""
import json
import statistics
import sys


def sample(path):
    r = json.load(open(path))
    robot = obstacle = wall = home = robots = clean = 0
    for run in r["per_run"]:
        for o in run["robot_outcomes"]:
            robots += 1
            home += bool(o["reached_goal"])
            for c in o.get("contacts", []):
                kind = c.get("with", "") if isinstance(c, dict) else str(c)
                kind = kind.lower()
                if kind == "robot":
                    robot += 1
                elif kind == "obstacle":
                    obstacle += 1
                else:
                    wall += 1
        clean += run["collisions"] == 0
    total = sum(run["collisions"] for run in r["per_run"])
    return {"report": path, "runs": len(r["per_run"]), "contacts": total,
            "robot": robot, "obstacle": obstacle, "wall": wall, "home": home, "robots": robots, "clean": clean}


def main():
    rows = [sample(p) for p in sys.argv[1:]]
    if not rows:
        sys.exit("usage: samples.py REPORT.json ...")
    print("| sample | runs | contacts | robot / obstacle / wall | home | clean runs |")
    print("| --- | --- | --- | --- | --- | --- |")
    for k, x in enumerate(rows, 1):
        print(f'| {k} | {x["runs"]} | {x["contacts"]} | {x["robot"]} / {x["obstacle"]} / {x["wall"]} | '
              f'{x["home"]} / {x["robots"]} | {x["clean"]} |')
    for key in ("contacts", "robot", "obstacle", "home", "clean"):
        v = [x[key] for x in rows]
        print(f"{key}: mean {statistics.mean(v):.1f}, least {min(v)}, most {max(v)}")


if __name__ == "__main__":
    main()
