#!/usr/bin/env python3
"""Hybrid-A* path quality against OMPL RRT* (Dubins) on the worlds of
`cargo run --release -p nomopp-planning --example quality_bench -- OUTDIR`.

For each world file it checks the Python disc check against ours (`compare.World`), then
runs OMPL RRTstar `--reps` times with one anytime solve of `max(budgets)` seconds whose
termination condition records the best cost at each budget (as `compare.py` does), and
prints per world and on average: our default (smoothed) length, our unsmoothed length, and
the ratios to OMPL's mean best length at each budget.

    python quality.py OUTDIR/*_*.json [--reps 5] [--budgets 1,5] [--seed 1]
"""
import argparse
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compare  # noqa: E402  (same directory)
from ompl import util as ou  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("worlds", nargs="+")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--budgets", default="1,5")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None, help="output JSON (default: ompl_quality.json next to the first input)")
    args = ap.parse_args()
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    ou.RNG.setSeed(args.seed)
    budgets = [float(b) for b in args.budgets.split(",")]
    t0 = time.time()
    load0 = os.getloadavg()
    rows = []
    for path in args.worlds:
        w = compare.World(path)
        check = w.verify_against_rust()
        ours = w.ours
        ha = ours["default"]
        raw = ours.get("unsmoothed", {})
        runs = [compare.run_once(w, "RRTstar", max(budgets), checkpoints=budgets) for _ in range(args.reps)]
        row = {
            "world": w.name,
            "checker_probe_mismatches": check["probe_mismatches"],
            "hybrid_astar_poses_blocked": check["hybrid_astar_poses_blocked"],
            "ha_length_m": ha.get("length_m"),
            "ha_time_s": ha.get("time_median_s"),
            "ha_checker": ha.get("checker"),
            "ha_min_clearance_m": ha.get("min_clearance_m"),
            "ha_unsmoothed_length_m": raw.get("length_m"),
            "ompl_invalid_paths": sum(1 for r in runs if r["exact"] and (not r["path_check"] or r["dense_blocked_poses"])),
        }
        for b in budgets:
            v = [r[f"best_at_{b:g}s"] for r in runs if r.get(f"best_at_{b:g}s") is not None]
            row[f"ompl_rrtstar_{b:g}s_found"] = f"{len(v)}/{len(runs)}"
            row[f"ompl_rrtstar_{b:g}s_mean_m"] = statistics.fmean(v) if v else None
            row[f"ratio_{b:g}s"] = (ha["length_m"] / row[f"ompl_rrtstar_{b:g}s_mean_m"]) if v and ha.get("ok") else None
            row[f"ratio_unsmoothed_{b:g}s"] = (raw["length_m"] / row[f"ompl_rrtstar_{b:g}s_mean_m"]) if v and raw.get("ok") else None
        rows.append(row)
        print(json.dumps(row), flush=True)
    summary = {}
    for b in budgets:
        r = [x[f"ratio_{b:g}s"] for x in rows if x[f"ratio_{b:g}s"] is not None]
        u = [x[f"ratio_unsmoothed_{b:g}s"] for x in rows if x[f"ratio_unsmoothed_{b:g}s"] is not None]
        summary[f"mean_ratio_{b:g}s"] = statistics.fmean(r) if r else None
        summary[f"max_ratio_{b:g}s"] = max(r) if r else None
        summary[f"worlds_with_ompl_path_{b:g}s"] = len(r)
        summary[f"mean_ratio_unsmoothed_{b:g}s"] = statistics.fmean(u) if u else None
    times = [x["ha_time_s"] for x in rows if x["ha_time_s"] is not None]
    summary["ha_time_median_s"] = statistics.median(times) if times else None
    summary["ha_checker_failures"] = sum(1 for x in rows if x["ha_checker"] != "ok")
    summary["ompl_invalid_paths"] = sum(x["ompl_invalid_paths"] for x in rows)
    meta = {"ompl_version": compare._ompl_version(), "args": vars(args), "wall_s": time.time() - t0,
            "loadavg_start": load0, "loadavg_end": os.getloadavg(), "cpus": os.cpu_count()}
    print("\nworld            | HA* m (raw)      | " + " | ".join(f"RRT* {b:g}s m [found] -> ratio" for b in budgets))
    for x in rows:
        cells = [f"{compare.fmt(x[f'ompl_rrtstar_{b:g}s_mean_m'])} [{x[f'ompl_rrtstar_{b:g}s_found']}] -> {compare.fmt(x[f'ratio_{b:g}s'], 3)}" for b in budgets]
        print(f"{x['world']:16} | {compare.fmt(x['ha_length_m'])} ({compare.fmt(x['ha_unsmoothed_length_m'])}) | " + " | ".join(cells))
    print(json.dumps(summary, indent=1))
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(args.worlds[0])), "ompl_quality.json")
    with open(out, "w") as f:
        json.dump({"meta": meta, "summary": summary, "worlds": rows}, f, indent=1)
    print(f"wrote {out} ({meta['wall_s']:.0f} s)", flush=True)
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
