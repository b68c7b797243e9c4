#!/usr/bin/env python3
"""Side-by-side comparison with OMPL.

Reads the worlds written by `cargo run --example export_worlds` (grid, start, goal, robot,
our exact distance field, our planners' results) and runs OMPL's RRT, RRTstar, RRTConnect and
InformedRRTstar on them: a Dubins state space with the same turning radius, bounds = the map
rectangle, a state validity checker built from OUR distance field with the same two-level disc
rule as planner-service/src/collision.rs, motions checked every <= half a cell of Dubins arc,
objective = path length. Prints the ratios against ours and writes them as JSON and CSV next
to the first input.

    python compare.py OUT/maze.json OUT/warehouse.json [--reps 10] [--budgets 1,5]
        [--target-max 10] [--seed 1]
"""
import argparse
import csv
import json
import math
import os
import statistics
import sys
import time

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

SQRT_2 = 1.4142135623730951  # == f64::consts::SQRT_2
FRAC_1_SQRT_2 = 0.7071067811865476  # == f64::consts::FRAC_1_SQRT_2


class World:
    """One exported world and the disc check of collision.rs on it."""

    def __init__(self, path):
        with open(path) as f:
            doc = json.load(f)
        self.doc = doc
        self.path = path
        self.name = doc["name"]
        m = doc["map"]
        self.w, self.h, self.res = m["width"], m["height"], m["resolution"]
        self.ox, self.oy = m["origin"]["x"], m["origin"]["y"]
        self.fx, self.fy = self.ox + self.w * self.res, self.oy + self.h * self.res
        df = doc["distance_field"]
        assert (df["width"], df["height"]) == (self.w, self.h)
        # The field is stored as f32 in Rust and read back as f64: the JSON numbers are the
        # shortest f32 spellings, so round-trip them through f32 to get the very same values.
        import array

        self.field = array.array("f", df["data"]).tolist()
        assert len(self.field) == self.w * self.h
        self.r = doc["robot_radius_m"]
        self.rho = doc["min_turning_radius_m"]
        self.start = doc["start"]
        self.goal = doc["goal"]
        self.ours = doc["ours"]
        self.checks = 0
        self._cache = {}
        # Precomputed thresholds of the O(1) accept / reject.
        self.accept_at = self.r + SQRT_2 * self.res  # D - sqrt2*res >= r
        self.reject_below = self.r - FRAC_1_SQRT_2 * self.res  # D + res/sqrt2 < r

    # --- collision.rs, Env::clearance / Env::disc_free -------------------------------
    def clearance_scan(self, x, y, cx, cy, cap):
        """Env::clearance verbatim: the edge distances and every blocked square within reach."""
        res, ox, oy, w, field = self.res, self.ox, self.oy, self.w, self.field
        best = min(cap, x - ox, self.fx - x, y - oy, self.fy - y)
        reach = math.ceil(best / res) + 1
        for qy in range(max(cy - reach, 0), min(cy + reach, self.h - 1) + 1):
            row = qy * w
            y0 = oy + qy * res
            for qx in range(max(cx - reach, 0), min(cx + reach, w - 1) + 1):
                if field[row + qx] == 0.0:
                    x0 = ox + qx * res
                    dx = max(x0 - x, x - (x0 + res), 0.0)
                    dy = max(y0 - y, y - (y0 + res), 0.0)
                    d = math.hypot(dx, dy)
                    if d < best:
                        best = d
        return max(best, 0.0)

    def _candidates(self, cx, cy, cap):
        """The blocked squares that can be nearest to some point of cell (cx, cy) within
        `cap`: those whose least distance to the cell is at most the least, over blocked
        squares, of their largest distance to the cell (any other is never the minimum).
        Computed once per narrow-band cell; the result is the same minimum as the scan."""
        res, ox, oy, w, field = self.res, self.ox, self.oy, self.w, self.field
        reach = math.ceil((cap + res) / res) + 1
        found = []
        for qy in range(max(cy - reach, 0), min(cy + reach, self.h - 1) + 1):
            for qx in range(max(cx - reach, 0), min(cx + reach, w - 1) + 1):
                if field[qy * w + qx] == 0.0:
                    gx, gy = abs(qx - cx), abs(qy - cy)
                    lo = math.hypot(max(gx - 1, 0), max(gy - 1, 0)) * res
                    hi = math.hypot(gx + 1, gy + 1) * res
                    found.append((lo, hi, ox + qx * res, oy + qy * res))
        if not found:
            return ()
        bound = min(cap, min(f[1] for f in found))
        return tuple((x0, y0) for lo, hi, x0, y0 in found if lo <= bound + 1e-9)

    def clearance(self, x, y, cx, cy, cap):
        key = cy * self.w + cx
        cand = self._cache.get(key)
        if cand is None:
            cand = self._cache[key] = self._candidates(cx, cy, cap)
        res = self.res
        best = min(cap, x - self.ox, self.fx - x, y - self.oy, self.fy - y)
        for x0, y0 in cand:
            dx = max(x0 - x, x - (x0 + res), 0.0)
            dy = max(y0 - y, y - (y0 + res), 0.0)
            d = math.hypot(dx, dy)
            if d < best:
                best = d
        return max(best, 0.0)

    def disc_free(self, x, y, r=None):
        if r is None:
            r = self.r
        if not (self.ox <= x < self.fx and self.oy <= y < self.fy):
            return False
        cx = min(int((x - self.ox) / self.res), self.w - 1)
        cy = min(int((y - self.oy) / self.res), self.h - 1)
        d = self.field[cy * self.w + cx]
        if d == 0.0:
            return False
        if d - SQRT_2 * self.res >= r:
            return True
        if d + FRAC_1_SQRT_2 * self.res < r:
            return False
        return self.clearance(x, y, cx, cy, r + self.res) >= r

    def is_valid(self, state):
        """The OMPL state validity checker (radius = the robot's)."""
        self.checks += 1
        x = state.getX()
        y = state.getY()
        if not (self.ox <= x < self.fx and self.oy <= y < self.fy):
            return False
        cx = int((x - self.ox) / self.res)
        cy = int((y - self.oy) / self.res)
        if cx >= self.w:
            cx = self.w - 1
        if cy >= self.h:
            cy = self.h - 1
        d = self.field[cy * self.w + cx]
        if d >= self.accept_at:
            return True
        if d == 0.0 or d < self.reject_below:
            return False
        return self.clearance(x, y, cx, cy, self.r + self.res) >= self.r

    def verify_against_rust(self):
        """Our checker must agree with Env::disc_free on the exported probe points, and pass
        every pose of our Hybrid-A* path."""
        pts = self.doc["probe"]["points"]
        r = self.doc["probe"]["radius_m"]
        bad = sum(1 for x, y, want in pts if self.disc_free(x, y, r) != want)
        # The cached clearance equals the verbatim scan of collision.rs wherever it is used.
        cap = r + self.res
        scan_bad = 0
        for x, y, _ in pts[:5000]:
            cx = min(int((x - self.ox) / self.res), self.w - 1)
            cy = min(int((y - self.oy) / self.res), self.h - 1)
            if self.field[cy * self.w + cx] > 0.0:
                if self.clearance(x, y, cx, cy, cap) != self.clearance_scan(x, y, cx, cy, cap):
                    scan_bad += 1
        ha = self.ours["hybrid_astar"]
        ha_bad = None
        if ha.get("ok") and "path" in ha:
            ha_bad = sum(1 for x, y, _ in ha["path"] if not self.disc_free(x, y))
        return {"probe_points": len(pts), "probe_mismatches": bad, "cached_vs_scan_clearance_mismatches": scan_bad, "hybrid_astar_poses_blocked": ha_bad}


PLANNERS = {
    "RRT": og.RRT,
    "RRTConnect": og.RRTConnect,
    "RRTstar": og.RRTstar,
    "InformedRRTstar": og.InformedRRTstar,
}
ANYTIME = {"RRTstar", "InformedRRTstar"}
# --range / --goal-bias (default: OMPL's own defaults, i.e. range 0.2 * max extent, bias 0.05).
TUNING = {}


def make_setup(world, planner_name):
    space = ob.DubinsStateSpace(world.rho)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, world.ox)
    bounds.setHigh(0, world.fx)
    bounds.setLow(1, world.oy)
    bounds.setHigh(1, world.fy)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(world.is_valid)
    si = ss.getSpaceInformation()
    # Motions are checked every (resolution * max extent) of Dubins arc length: half a cell.
    si.setStateValidityCheckingResolution(0.5 * world.res / si.getMaximumExtent())
    # OMPL's Dubins motion validator: computes the Dubins curve once per motion and checks
    # states along it (the default DiscreteMotionValidator recomputes it for every state).
    mv = ob.DubinsMotionValidator(si)
    si.setMotionValidator(mv)
    start = space.allocState()
    start.setX(world.start["x"]); start.setY(world.start["y"]); start.setYaw(world.start["theta"])
    goal = space.allocState()
    goal.setX(world.goal["x"]); goal.setY(world.goal["y"]); goal.setYaw(world.goal["theta"])
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    planner = PLANNERS[planner_name](si)
    if TUNING.get("range"):
        planner.setRange(TUNING["range"])
    if TUNING.get("goal_bias") is not None:
        planner.setGoalBias(TUNING["goal_bias"])
    ss.setPlanner(planner)
    ss.setup()
    return ss, planner, (space, start, goal, mv)


def dense_check(world, ss, path, step=0.01):
    """Re-checks a returned path densely (every `step` m of Dubins arc): blocked poses."""
    p = og.PathGeometric(path)
    n = max(2, int(math.ceil(p.length() / step)) + 1)
    p.interpolate(n)
    return sum(1 for i in range(p.getStateCount()) if not world.disc_free(p.getState(i).getX(), p.getState(i).getY()))


def run_once(world, planner_name, budget_s, checkpoints=(), target=None, stop_at_target=False):
    """One OMPL solve. For the anytime planners the termination condition polls the best
    cost every iteration: it records the cost at each checkpoint time and the first time the
    cost reaches `target` (our Hybrid-A* length), and can stop there."""
    ss, planner, _keep = make_setup(world, planner_name)
    world.checks = 0
    hist = []  # (t, best cost) on every change
    reached = [None]
    t0 = [0.0]
    anytime = planner_name in ANYTIME

    def term():
        t = time.perf_counter() - t0[0]
        if anytime:
            c = planner.bestCost().value()
            if not hist or c != hist[-1][1]:
                hist.append((t, c))
                if target is not None and reached[0] is None and c <= target:
                    reached[0] = t
                    if stop_at_target:
                        return True
            # Once our length is reached and every checkpoint is past, nothing is left to measure.
            if reached[0] is not None and t >= max(checkpoints, default=0.0):
                return True
        return t >= budget_s

    ptc = ob.PlannerTerminationCondition(term)
    t0[0] = time.perf_counter()
    status = ss.solve(ptc)
    wall = time.perf_counter() - t0[0]
    out = {
        "planner": planner_name,
        "budget_s": budget_s,
        "status": status.asString(),
        "time_s": wall,
        "ompl_time_s": ss.getLastPlanComputationTime(),
        "state_checks": world.checks,
        "exact": bool(ss.haveExactSolutionPath()),
    }
    if anytime:
        out["iterations"] = planner.numIterations()
    if out["exact"]:
        path = ss.getSolutionPath()
        out["length_m"] = path.length()
        out["path_check"] = bool(path.check())
        out["dense_blocked_poses"] = dense_check(world, ss, path)
    for cp in checkpoints:
        best = math.inf
        for t, c in hist:
            if t <= cp:
                best = c
        out[f"best_at_{cp:g}s"] = best if math.isfinite(best) else None
    if target is not None and anytime:
        out["time_to_target_s"] = reached[0]
    return out


def mean(v):
    return statistics.fmean(v) if v else None


def median(v):
    return statistics.median(v) if v else None


def fmt(x, nd=2):
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    return f"{x:.{nd}f}"


def ratio(a, b):
    return a / b if (a is not None and b) else None


def compare_world(world, reps, budgets, target_max):
    print(f"\n=== {world.name} ({world.w} x {world.h} cells at {world.res} m, "
          f"start {world.start}, goal {world.goal}) ===", flush=True)
    check = world.verify_against_rust()
    print(f"checker vs Env::disc_free: {check}", flush=True)
    ha = world.ours["hybrid_astar"]
    ha_len = ha.get("length_m") if ha.get("ok") else None
    ha_time = ha.get("time_s") if ha.get("ok") else None
    print(f"ours hybrid_astar: ok={ha.get('ok')} length={fmt(ha_len)} m time={fmt(ha_time, 3)} s "
          f"{'' if ha.get('ok') else ha.get('error')}", flush=True)
    results = {}
    b_short, b_long = min(budgets), max(budgets)
    for name in PLANNERS:
        runs = []
        for rep in range(reps):
            if name in ANYTIME:
                # A short run with the short budget, and one long run that records the best
                # cost at every budget and the time to reach our Hybrid-A* length; it stops
                # when it gets there or at max(target_max, longest budget).
                short = run_once(world, name, b_short)
                long_budget = max(target_max, b_long)
                long = run_once(world, name, long_budget, checkpoints=budgets, target=ha_len)
                r = {"rep": rep, "short": short, "long": long}
                print(f"  {name} rep {rep}: {b_short:g}s -> {fmt(short.get('length_m'))} m "
                      f"(valid {short.get('path_check')}, {short['state_checks']} checks, "
                      f"{short.get('iterations')} it); "
                      + ", ".join(f"{b:g}s -> {fmt(long.get(f'best_at_{b:g}s'))}" for b in budgets)
                      + f", at stop ({fmt(long['time_s'])} s) -> {fmt(long.get('length_m'))}"
                      + f"; reaches HA* {fmt(ha_len)} m at {fmt(long.get('time_to_target_s'), 3)} s",
                      flush=True)
            else:
                r = {"rep": rep, "run": run_once(world, name, b_long)}
                x = r["run"]
                print(f"  {name} rep {rep}: {x['status']} length {fmt(x.get('length_m'))} m "
                      f"in {fmt(x['time_s'], 3)} s (valid {x.get('path_check')}, "
                      f"dense blocked {x.get('dense_blocked_poses')}, {x['state_checks']} checks)",
                      flush=True)
            runs.append(r)
        results[name] = runs
    return check, ha_len, ha_time, results


def summarise(world, check, ha_len, ha_time, results, reps, budgets, target_max):
    b_short, b_long = min(budgets), max(budgets)
    ours = world.ours
    rrt_ok = [r["length_m"] for r in ours["rrt"]["runs"] if r.get("ok")]
    row = {
        "world": world.name,
        "reps": reps,
        "checker_probe_mismatches": check["probe_mismatches"],
        "ours_hybrid_astar_length_m": ha_len,
        "ours_hybrid_astar_time_s": ha_time,
        "ours_rrt_success": f"{len(rrt_ok)}/{len(ours['rrt']['runs'])}",
        "ours_rrt_length_mean_m": mean(rrt_ok),
        "ours_rrt_time_mean_s": mean([r["time_s"] for r in ours["rrt"]["runs"] if r.get("ok")]),
    }
    # The strengthened RRT (cheapest of the k nearest as parent), if exported.
    if "rrt_cheapest_of_k" in ours:
        ck = [r["length_m"] for r in ours["rrt_cheapest_of_k"]["runs"] if r.get("ok")]
        row["ours_rrt_cheapest_of_k_success"] = f"{len(ck)}/{len(ours['rrt_cheapest_of_k']['runs'])}"
        row["ours_rrt_cheapest_of_k_length_mean_m"] = mean(ck)
    for key, v in ours["rrt_star"].items():
        lens = [r["length_m"] for r in v["runs"] if r.get("ok")]
        row[f"ours_rrt_star_{float(key):g}s_success"] = f"{len(lens)}/{len(v['runs'])}"
        row[f"ours_rrt_star_{float(key):g}s_length_mean_m"] = mean(lens)
    for name, runs in results.items():
        if name in ANYTIME:
            short = [r["short"] for r in runs]
            longs = [r["long"] for r in runs]
            s_ok = [x["length_m"] for x in short if x["exact"]]
            row[f"ompl_{name}_{b_short:g}s_success"] = f"{len(s_ok)}/{len(short)}"
            row[f"ompl_{name}_{b_short:g}s_length_mean_m"] = mean(s_ok)
            row[f"ompl_{name}_{b_short:g}s_length_min_m"] = min(s_ok) if s_ok else None
            for b in budgets:
                v = [x[f"best_at_{b:g}s"] for x in longs if x.get(f"best_at_{b:g}s") is not None]
                row[f"ompl_{name}_best_at_{b:g}s_success"] = f"{len(v)}/{len(longs)}"
                row[f"ompl_{name}_best_at_{b:g}s_length_mean_m"] = mean(v)
            lb = max(target_max, b_long)
            l_ok = [x["length_m"] for x in longs if x["exact"]]
            row[f"ompl_{name}_final_length_mean_m"] = mean(l_ok)
            row[f"ompl_{name}_final_length_min_m"] = min(l_ok) if l_ok else None
            tt = [x.get("time_to_target_s") for x in longs]
            reached = [t for t in tt if t is not None]
            row[f"ompl_{name}_reached_hybrid_astar_length"] = f"{len(reached)}/{len(tt)} within {lb:g} s"
            # Median with the runs that never reached it counted as > lb (infinite).
            med = median([t if t is not None else math.inf for t in tt]) if tt else None
            row[f"ompl_{name}_time_to_hybrid_astar_length_median_s"] = (
                med if med is not None and math.isfinite(med) else (f">{lb:g}" if tt else None))
            row[f"ompl_{name}_invalid_paths"] = sum(
                1 for x in short + longs if x["exact"] and (not x["path_check"] or x["dense_blocked_poses"]))
        else:
            xs = [r["run"] for r in runs]
            ok = [x["length_m"] for x in xs if x["exact"]]
            row[f"ompl_{name}_success"] = f"{len(ok)}/{len(xs)}"
            row[f"ompl_{name}_length_mean_m"] = mean(ok)
            row[f"ompl_{name}_time_mean_s"] = mean([x["time_s"] for x in xs if x["exact"]])
            row[f"ompl_{name}_invalid_paths"] = sum(
                1 for x in xs if x["exact"] and (not x["path_check"] or x["dense_blocked_poses"]))
    # The headline ratios.
    star_short = row.get(f"ompl_RRTstar_{b_short:g}s_length_mean_m")
    # Over the runs that found a path in the short budget (a run without one counts as
    # infinitely long, i.e. ratio 0, and is only reported in the success count).
    row["ratio_ha_len_over_ompl_rrtstar_1s"] = ratio(ha_len, star_short)
    row["ompl_rrtstar_1s_success"] = row.get(f"ompl_RRTstar_{b_short:g}s_success")
    row["ratio_ha_len_over_our_rrt"] = ratio(ha_len, row["ours_rrt_length_mean_m"])
    row["ratio_ha_len_over_our_rrt_cheapest_of_k"] = ratio(ha_len, row.get("ours_rrt_cheapest_of_k_length_mean_m"))
    row["ratio_ha_len_over_ompl_rrt"] = ratio(ha_len, row.get("ompl_RRT_length_mean_m"))
    med = row.get("ompl_RRTstar_time_to_hybrid_astar_length_median_s")
    if isinstance(med, float):
        row["ratio_ha_time_over_ompl_rrtstar_time_to_ha_len"] = ratio(ha_time, med)
    elif isinstance(med, str) and ha_time is not None:
        # Not reached within the long budget: the ratio is below ha_time / budget.
        row["ratio_ha_time_over_ompl_rrtstar_time_to_ha_len"] = f"<{ha_time / max(target_max, b_long):.4f}"
    else:
        row["ratio_ha_time_over_ompl_rrtstar_time_to_ha_len"] = None
    return row


def print_table(rows, budgets, target_max):
    b_short, b_long = min(budgets), max(budgets)
    lb = max(target_max, b_long)
    lines = [
        ("Hybrid-A* (ours) length m / time s", lambda r: f"{fmt(r['ours_hybrid_astar_length_m'])} / {fmt(r['ours_hybrid_astar_time_s'], 3)}"),
        ("RRT (ours) mean length m [succ]", lambda r: f"{fmt(r['ours_rrt_length_mean_m'])} [{r['ours_rrt_success']}]"),
        ("RRT cheapest-of-k (ours) mean length m [succ]", lambda r: f"{fmt(r.get('ours_rrt_cheapest_of_k_length_mean_m'))} [{r.get('ours_rrt_cheapest_of_k_success')}]"),
    ]
    for b in budgets:
        lines.append((f"RRT* (ours) {b:g} s mean length m", lambda r, b=b: f"{fmt(r.get(f'ours_rrt_star_{b:g}s_length_mean_m'))} [{r.get(f'ours_rrt_star_{b:g}s_success')}]"))
    for name in [n for n in ("RRT", "RRTConnect") if n in PLANNERS]:
        lines.append((f"OMPL {name} mean length m / time s [succ]", lambda r, n=name: f"{fmt(r[f'ompl_{n}_length_mean_m'])} / {fmt(r[f'ompl_{n}_time_mean_s'], 3)} [{r[f'ompl_{n}_success']}]"))
    for name in [n for n in ("RRTstar", "InformedRRTstar") if n in PLANNERS]:
        lines.append((f"OMPL {name} {b_short:g} s run mean length m", lambda r, n=name: f"{fmt(r[f'ompl_{n}_{b_short:g}s_length_mean_m'])} [{r[f'ompl_{n}_{b_short:g}s_success']}]"))
        for b in budgets:
            lines.append((f"OMPL {name} best at {b:g} s mean m", lambda r, n=name, b=b: f"{fmt(r[f'ompl_{n}_best_at_{b:g}s_length_mean_m'])} [{r[f'ompl_{n}_best_at_{b:g}s_success']}]"))
        lines.append((f"OMPL {name} time to HA* length (median)", lambda r, n=name: f"{fmt(r[f'ompl_{n}_time_to_hybrid_astar_length_median_s'], 3)} ({r[f'ompl_{n}_reached_hybrid_astar_length']})"))
    lines += [
        ("HA* len / OMPL RRT* 1 s len (<= 0.9)", lambda r: f"{fmt(r.get('ratio_ha_len_over_ompl_rrtstar_1s'), 3)} (over {r.get('ompl_rrtstar_1s_success')} solved)"),
        ("HA* len / our RRT len (<= 0.75)", lambda r: fmt(r["ratio_ha_len_over_our_rrt"], 3)),
        ("HA* len / our RRT cheapest-of-k len", lambda r: fmt(r.get("ratio_ha_len_over_our_rrt_cheapest_of_k"), 3)),
        ("HA* len / OMPL RRT len", lambda r: fmt(r.get("ratio_ha_len_over_ompl_rrt"), 3)),
        ("HA* time / OMPL RRT* time to HA* len (<= 0.05)", lambda r: fmt(r.get("ratio_ha_time_over_ompl_rrtstar_time_to_ha_len"), 4)),
        ("checker mismatches vs Rust (probe)", lambda r: str(r["checker_probe_mismatches"])),
    ]
    w0 = max(len(l[0]) for l in lines)
    cols = [r["world"] for r in rows]
    cw = max(28, *(len(c) for c in cols))
    print("\n" + "".ljust(w0) + " | " + " | ".join(c.ljust(cw) for c in cols))
    print("-" * (w0 + (cw + 3) * len(cols)))
    for label, f in lines:
        print(label.ljust(w0) + " | " + " | ".join(str(f(r)).ljust(cw) for r in rows))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("worlds", nargs="+")
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--budgets", default="1,5", help="time budgets in seconds, comma separated")
    ap.add_argument("--target-max", type=float, default=10.0,
                    help="longest run of RRT*/InformedRRT* when timing how long they take to reach our Hybrid-A* length")
    ap.add_argument("--seed", type=int, default=1, help="OMPL's global RNG seed (ompl.util.RNG.setSeed)")
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--range", type=float, default=None, help="planner range, m (default: OMPL's)")
    ap.add_argument("--goal-bias", type=float, default=None, help="goal bias (default: OMPL's 0.05)")
    ap.add_argument("--out", default=None, help="output stem (default: ompl_compare next to the first input)")
    args = ap.parse_args()
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    ou.RNG.setSeed(args.seed)
    TUNING["range"] = args.range
    TUNING["goal_bias"] = args.goal_bias
    for k in list(PLANNERS):
        if k not in args.planners.split(","):
            del PLANNERS[k]
    budgets = [float(b) for b in args.budgets.split(",")]
    t_start = time.time()
    load_start = os.getloadavg()
    rows, raw = [], {}
    for path in args.worlds:
        world = World(path)
        check, ha_len, ha_time, results = compare_world(world, args.reps, budgets, args.target_max)
        rows.append(summarise(world, check, ha_len, ha_time, results, args.reps, budgets, args.target_max))
        raw[world.name] = {"checker": check, "ompl_runs": results}
    stem = args.out or os.path.join(os.path.dirname(os.path.abspath(args.worlds[0])), "ompl_compare")
    meta = {
        "ompl_version": _ompl_version(),
        "python": sys.version.split()[0],
        "args": vars(args),
        "wall_s": time.time() - t_start,
        "loadavg_start": load_start,
        "loadavg_end": os.getloadavg(),
        "cpus": os.cpu_count(),
        "motion_check_step_m": "0.5 * resolution of Dubins arc",
    }
    with open(stem + ".json", "w") as f:
        json.dump({"meta": meta, "table": rows, "runs": raw}, f, indent=1)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(stem + ".csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=keys)
        wr.writeheader()
        for r in rows:
            wr.writerow(r)
    print_table(rows, budgets, args.target_max)
    print(f"\nwrote {stem}.json and {stem}.csv ({meta['wall_s']:.0f} s)", flush=True)
    sys.stdout.flush()
    sys.stderr.flush()
    # Skip interpreter teardown: the OMPL 2.0.1 nanobind module prints leak reports at exit.
    os._exit(0)


def _ompl_version():
    try:
        from importlib.metadata import version

        return version("ompl")
    except Exception:  # pragma: no cover
        return "unknown"


if __name__ == "__main__":
    main()
