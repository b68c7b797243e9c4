#!/usr/bin/env python3
"""What one state validity check costs OMPL here: the Python checker of compare.py called on
N random states of a world, directly and through OMPL (`SpaceInformation.isValid`, which goes
C++ -> Python like the planners' calls), against a C++ all-valid checker through the same
path (the loop's own cost). The difference is what each of a planner's checks costs on top
of OMPL's C++ work; our planners' checks (Env::disc_free, in-process Rust) do not pay it.

    python checker_cost.py OUT/maze.json [N]
"""
import os
import random
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compare  # noqa: E402
from ompl import base as ob  # noqa: E402
from ompl import util as ou  # noqa: E402


def main():
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    world = compare.World(sys.argv[1])
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 200_000
    ss, _planner, keep = compare.make_setup(world, "RRT")
    space = keep[0]
    si = ss.getSpaceInformation()
    rng = random.Random(1)
    states = []
    for _ in range(n):
        s = space.allocState()
        s.setX(world.ox + rng.random() * (world.fx - world.ox))
        s.setY(world.oy + rng.random() * (world.fy - world.oy))
        s.setYaw(0.0)
        states.append(s)
    # Warm the narrow-band cache once, as a planner run does as it goes.
    for s in states:
        world.is_valid(s)
    t = time.perf_counter()
    for s in states:
        world.is_valid(s)
    direct = (time.perf_counter() - t) / n
    t = time.perf_counter()
    for s in states:
        si.isValid(s)
    via_ompl = (time.perf_counter() - t) / n
    ss2, _p2, keep2 = compare.make_setup(world, "RRT")
    si2 = ss2.getSpaceInformation()
    si2.setStateValidityChecker(ob.AllValidStateValidityChecker(si2))
    t = time.perf_counter()
    for s in states:
        si2.isValid(s)
    loop_only = (time.perf_counter() - t) / n
    print(f"{world.name}: {n} random states; Python checker direct {direct * 1e6:.2f} us/check, "
          f"through OMPL si.isValid {via_ompl * 1e6:.2f} us/check, "
          f"same loop with a C++ all-valid checker {loop_only * 1e6:.2f} us/check "
          f"=> C++->Python check ~{(via_ompl - loop_only) * 1e6:.2f} us/check", flush=True)
    os._exit(0)


if __name__ == "__main__":
    main()
