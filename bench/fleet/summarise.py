#!/usr/bin/env python3
"""Table of the fleet coordination reports in a folder (bench/fleet/coordination.sh).

Per scenario and coordination: runs, success (every robot at its goal, no contact), runs
with a contact, contacts, makespan (simulated seconds until the last robot arrived, mean
over successful runs), travel over the unobstructed path (each robot's travelled length
over its first global plan, mean), waits and replans per robot, and the global planning
time (mean, p99 over every robot's first plan)."""
import csv
import json
import pathlib
import statistics
import sys


def pct(xs, q):
    xs = sorted(xs)
    if not xs:
        return float("nan")
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def row(path):
    r = json.loads(path.read_text())
    runs = r["per_run"]
    ok = [x for x in runs if x["success"]]
    outcomes = [o for x in runs for o in x["robot_outcomes"]]
    stretch = [o["travelled_length"] / o["global_path_length"] for o in outcomes
               if o["reached_goal"] and o["global_path_length"] > 0]
    plan_t = [o["global_planning_time_s"] for o in outcomes if o["global_planning_time_s"] > 0]
    scenario, coordination = path.stem.rsplit("-", 1)
    return {
        "scenario": scenario,
        "coordination": coordination,
        "robots": r["robots"],
        "runs": len(runs),
        "success": len(ok) / len(runs),
        "runs_with_contact": sum(1 for x in runs if x["collisions"] > 0),
        "contacts": sum(x["collisions"] for x in runs),
        "makespan_s": statistics.mean(x["sim_time_s"] for x in ok) if ok else float("nan"),
        "travel_over_unobstructed": statistics.mean(stretch) if stretch else float("nan"),
        "waits_per_robot": statistics.mean(o["waits"] for o in outcomes),
        "replans_per_robot": statistics.mean(o["replans"] for o in outcomes),
        "plan_time_mean_ms": 1e3 * statistics.mean(plan_t) if plan_t else float("nan"),
        "plan_time_p99_ms": 1e3 * pct(plan_t, 0.99),
    }


def main():
    folder = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "bench/fleet/out")
    rows = [row(p) for p in sorted(folder.glob("*-schedule.json")) + sorted(folder.glob("*-reactive.json"))]
    rows.sort(key=lambda x: (x["scenario"], x["coordination"] != "schedule"))
    if not rows:
        sys.exit(f"no reports in {folder}")
    with open(folder / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    head = ["scenario", "coordination", "robots", "runs", "success", "runs w/ contact", "contacts",
            "makespan (s)", "travel / unobstructed", "waits / robot", "replans / robot", "plan ms mean / p99"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for x in rows:
        lines.append("| " + " | ".join([
            x["scenario"], x["coordination"], str(x["robots"]), str(x["runs"]), f'{100 * x["success"]:.0f}%',
            str(x["runs_with_contact"]), str(x["contacts"]), f'{x["makespan_s"]:.1f}',
            f'{x["travel_over_unobstructed"]:.3f}', f'{x["waits_per_robot"]:.2f}', f'{x["replans_per_robot"]:.2f}',
            f'{x["plan_time_mean_ms"]:.1f} / {x["plan_time_p99_ms"]:.1f}']) + " |")
    (folder / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
