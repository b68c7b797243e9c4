#!/usr/bin/env python3
"""A real ROS 2 node (rclpy on FastDDS, or rmw_cyclonedds_cpp) against nomopp's front
behind zenoh-bridge-ros2dds.

run.sh starts it after the bridge and before `planner-service serve --ros2 bridge`:
1. publishes a nav_msgs/OccupancyGrid on `/map`, reliable + TRANSIENT_LOCAL, keep last 1
   (as Nav2's map_server), then prints `MAP_PUBLISHED` (run.sh starts the service on
   that line, so the map is published before the planner exists);
2. subscribes `/plan` (nav_msgs/Path);
3. waits for the `compute_path_to_pose` action server (nav2_msgs/action/ComputePathToPose,
   generated from the vendored Jazzy .action), which appears once the front's queryables
   match the bridge's queriers;
4. sends goals with an rclpy ActionClient: free space (SUCCEEDED, frame, first and last
   poses near start and goal, every pose in a free cell, the gap above the wall used), a
   goal in the wall (GOAL_OCCUPIED 206), an unknown planner_id (INVALID_PLANNER 201),
   use_start false (TF_ERROR 202); and checks `/plan` carried the free-space path;
5. times the goal-to-path round trip through the bridge (`--rounds` goals: send_goal and
   get_result when replies come, else send_goal to the `/plan` message it brings) and,
   with `--zenoh ENDPOINT`, a native plan query (docs/protocol.md) of the same goal on the
   same map from a zenoh session of its own (eclipse-zenoh), whose path must equal
   `/plan`'s pose for pose.
The bridge cannot deliver the action's replies to an rmw_fastrtps client (docs/ros2.md,
"Bridge mode"): when the first goal's reply does not come, the node says so (`xfail`),
checks `/plan`, only sends the refused goals and prints `REPLIES no`, and run.sh checks
their codes in the front's log. With rmw_cyclonedds_cpp the replies come and every check
is made on the results.
One line per check (`ok   ...` / `FAIL ...`); exit status 0 only when all passed.
Every wait has a timeout; none is a fixed sleep.
"""
import argparse
import json
import math
import sys
import time

import rclpy
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped
from nav2_msgs.action import ComputePathToPose
from nav_msgs.msg import OccupancyGrid, Path
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# The grid of ros2/tests/front.rs and the rmw_zenoh peer: 20 x 10 cells of 0.5 m, origin
# (-2, -1), a wall at x in [3, 3.5) for y below 2.5 (cells cy 0..6 of column 10).
W, H, RES, OX, OY = 20, 10, 0.5, -2.0, -1.0
WALL_CX, WALL_TOP_CY = 10, 6
START, GOAL = (-1.0, 0.0), (6.0, 0.0)

failures = []


def check(ok, what):
    print(('ok   ' if ok else 'FAIL ') + what, flush=True)
    if not ok:
        failures.append(what)
    return ok


def phase(name, t0):
    print(f'time {name}: {time.monotonic() - t0:.2f} s', flush=True)


def make_grid(stamp):
    g = OccupancyGrid()
    g.header.frame_id = 'map'
    g.header.stamp = stamp
    g.info.resolution = RES
    g.info.width = W
    g.info.height = H
    g.info.origin.position.x = OX
    g.info.origin.position.y = OY
    g.info.origin.orientation.w = 1.0
    cells = [0] * (W * H)
    for cy in range(WALL_TOP_CY + 1):
        cells[cy * W + WALL_CX] = 100
    g.data = cells
    return g


def cell(x, y):
    cx, cy = math.floor((x - OX) / RES), math.floor((y - OY) / RES)
    if not (0 <= cx < W and 0 <= cy < H):
        return None
    return cx, cy


def is_free(x, y, grid):
    c = cell(x, y)
    return c is not None and grid.data[c[1] * W + c[0]] == 0


def pose(x, y, frame='map'):
    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x = x
    p.pose.position.y = y
    p.pose.orientation.w = 1.0
    return p


class Peer:
    def __init__(self, node, timeout):
        self.node = node
        self.timeout = timeout
        self.client = ActionClient(node, ComputePathToPose, 'compute_path_to_pose')
        self.pending = []
        self.last_handle = None

    def spin_until(self, future, timeout=None):
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout or self.timeout)
        return future.result() if future.done() else None

    @staticmethod
    def goal(goal_pose, start_pose, planner_id, use_start):
        goal = ComputePathToPose.Goal()
        goal.goal = goal_pose
        goal.start = start_pose
        goal.planner_id = planner_id
        goal.use_start = use_start
        return goal

    def send_only(self, goal_pose, start_pose, planner_id, use_start):
        """Sends a goal and does not wait for its reply."""
        self.pending.append(self.client.send_goal_async(self.goal(goal_pose, start_pose, planner_id, use_start)))

    def call(self, goal_pose, start_pose, planner_id='astar', use_start=True, timeout=None):
        """(accepted, status, result) of one goal; None on a timeout."""
        handle = self.spin_until(self.client.send_goal_async(self.goal(goal_pose, start_pose, planner_id, use_start)), timeout)
        if handle is None:
            return None
        self.last_handle = handle
        if not handle.accepted:
            return (False, None, None)
        res = self.spin_until(handle.get_result_async())
        if res is None:
            return None
        return (True, res.status, res.result)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--timeout', type=float, default=30.0, help='each wait, seconds')
    ap.add_argument('--reply-timeout', type=float, default=5.0,
                    help='how long a send_goal reply may take before the goal is sent again, seconds')
    ap.add_argument('--rounds', type=int, default=20, help='timed goal round trips (and native queries)')
    ap.add_argument('--zenoh', help="the service's zenoh endpoint, for the native plan query it is compared with")
    ap.add_argument('--prefix', default='nomopp')
    ap.add_argument('--map-id', default='ros', help="the nomopp map id the front installs /map under")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('nomopp_bridge_test')
    t0 = time.monotonic()

    # 1. /map, TRANSIENT_LOCAL, published before the planner exists.
    map_qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    map_pub = node.create_publisher(OccupancyGrid, '/map', map_qos)
    grid = make_grid(node.get_clock().now().to_msg())
    map_pub.publish(grid)
    print('MAP_PUBLISHED', flush=True)

    # 2. /plan.
    plans = []
    node.create_subscription(Path, '/plan', plans.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    # 3. The action server (the front, through the bridge).
    peer = Peer(node, args.timeout)
    t = time.monotonic()
    up = peer.client.wait_for_server(timeout_sec=args.timeout * 2)
    phase('action server visible (service start + bridge routes)', t)
    if not check(up, 'compute_path_to_pose action server visible over DDS'):
        return finish(node)

    # 4a. Free space. The map reached the planner through the bridge's TRANSIENT_LOCAL route
    # only after the front subscribed, so the first goal may come before it is installed;
    # it is resent (bounded) until a path comes back, on the action's result or on /plan.
    t = time.monotonic()
    deadline = t + args.timeout
    tries, r = 0, None
    while True:
        tries += 1
        r = peer.call(pose(*GOAL), pose(*START), timeout=args.reply_timeout)
        waiting_map = (r is not None and r[0] and r[1] == GoalStatus.STATUS_ABORTED
                       and r[2].error_code == ComputePathToPose.Result.UNKNOWN and 'unknown_map' in r[2].error_msg)
        if (r is not None and not waiting_map) or time.monotonic() > deadline:
            break
        end = time.monotonic() + 1.0
        while not plans and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        if plans:
            break
    phase(f'first goal answered ({tries} tries)', t)
    replies = r is not None
    if replies:
        accepted, status, result = r
        check(accepted, 'free-space goal accepted (send_goal reply through the bridge)')
        ok = check(status == GoalStatus.STATUS_SUCCEEDED and result.error_code == 0,
                   f'free-space goal SUCCEEDED, error_code 0 (status {status}, code {result and result.error_code}, '
                   f'{result and result.error_msg!r}) after {tries} tries (map published before the planner started)')
        if ok:
            check_path(result.path, grid, 'result path')
            # cancel_goal on the finished goal: ERROR_GOAL_TERMINATED, as rcl_action answers.
            cancel = peer.spin_until(peer.last_handle.cancel_goal_async())
            check(cancel is not None and cancel.return_code == 3,
                  f'cancel_goal of the finished goal: ERROR_GOAL_TERMINATED (3) '
                  f'(got {None if cancel is None else cancel.return_code})')
    else:
        # zenoh-bridge-ros2dds 1.10.2 writes every service reply with rmw_cyclonedds's
        # 16-byte request header in the payload and no related sample identity; an
        # rmw_fastrtps client drops it (FastDDS logs "Change payload size ... larger than
        # the history payload size"). The goals still reach the planner: /plan shows it.
        print('xfail action replies (send_goal, get_result) do not reach this rmw_fastrtps client through '
              'zenoh-bridge-ros2dds 1.10.2: it supports services and actions for rmw_cyclonedds only '
              '(docs/ros2.md, "Bridge mode")', flush=True)
    # /plan carries the free-space path (the goal went through the bridge and was planned).
    t = time.monotonic()
    end = t + args.timeout
    while not plans and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    phase('/plan received', t)
    if check(bool(plans), f'/plan received a nav_msgs/Path (goal sent through the bridge, {tries} tries)'):
        got = check_path(plans[-1], grid, '/plan')
        if replies and r[2] is not None:
            check(got == [(p.pose.position.x, p.pose.position.y) for p in r[2].path.poses], '/plan is the result path')
    phase('free-space goal', t0)

    # 4c. Round trips: goal to path through the bridge, against the native query.
    if plans:
        through = bridged_round_trips(node, peer, plans, args.rounds, replies, args.timeout)
        if check(len(through) == args.rounds, f'{len(through)} of {args.rounds} timed goals brought their path back'):
            print(f'time round trip goal to path through the bridge ({"send_goal + get_result" if replies else "send_goal to /plan"}): '
                  f'{summary_ms(through)}', flush=True)
        if args.zenoh:
            native, path = native_round_trips(args.zenoh, args.prefix, args.map_id, args.rounds, args.timeout)
            if check(len(native) == args.rounds, f'{len(native)} of {args.rounds} native plan queries answered'):
                print(f'time round trip native plan query (zenoh get, same map and goal): {summary_ms(native)}', flush=True)
            bridged = [(p.pose.position.x, p.pose.position.y) for p in plans[-1].poses]
            check(path is not None and len(path) == len(bridged)
                  and all(math.dist(a, b) < 1e-9 for a, b in zip(path, bridged)),
                  f'native plan equals /plan pose for pose ({0 if path is None else len(path)} vs {len(bridged)} poses)')

    # 4b. Refusals, as Nav2's codes: checked on the results when replies arrive; else the
    # goals are only sent (run.sh checks the codes the front logged for them).
    t = time.monotonic()
    R = ComputePathToPose.Result
    for what, goal, start, planner, use_start, code in [
        ('goal in a wall', pose(3.2, 0.0), pose(*START), 'astar', True, R.GOAL_OCCUPIED),
        ('unknown planner_id', pose(*GOAL), pose(*START), 'navfn', True, R.INVALID_PLANNER),
        ('use_start false', pose(*GOAL), pose(*START), 'astar', False, R.TF_ERROR),
    ]:
        if not replies:
            peer.send_only(goal, start, planner, use_start)
            print(f'sent {what} (expect error_code {code})', flush=True)
            continue
        r = peer.call(goal, start, planner_id=planner, use_start=use_start)
        if check(r is not None and r[0], f'{what}: goal answered and accepted'):
            _, status, result = r
            check(status == GoalStatus.STATUS_ABORTED and result.error_code == code,
                  f'{what}: ABORTED with error_code {code} (got status {status}, code {result.error_code}, '
                  f'{result.error_msg!r})')
            check(len(result.path.poses) == 0, f'{what}: empty path')
    if not replies:
        # Let DDS deliver the last request before the node goes.
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    phase('refusal goals', t)
    print(f'REPLIES {"yes" if replies else "no"}', flush=True)
    return finish(node)


def summary_ms(times):
    xs = sorted(times)
    return (f'median {1e3 * xs[len(xs) // 2]:.1f} ms, p90 {1e3 * xs[min(len(xs) - 1, int(0.9 * len(xs)))]:.1f} ms, '
            f'min {1e3 * xs[0]:.1f} ms ({len(xs)} rounds)')


def bridged_round_trips(node, peer, plans, rounds, replies, timeout):
    """Seconds from each goal sent to its path back, one goal at a time; stops at the first
    that brings none within `timeout`."""
    times = []
    for _ in range(rounds):
        t = time.monotonic()
        if replies:
            r = peer.call(pose(*GOAL), pose(*START), timeout=timeout)
            if r is None or not r[0] or r[1] != GoalStatus.STATUS_SUCCEEDED:
                break
        else:
            n = len(plans)
            peer.send_only(pose(*GOAL), pose(*START), 'astar', True)
            end = t + timeout
            while len(plans) == n and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.01)
            if len(plans) == n:
                break
        times.append(time.monotonic() - t)
    return times


def native_round_trips(endpoint, prefix, map_id, rounds, timeout):
    """Seconds to the first reply of each native plan query (after one untimed query that
    sets up the routes), and the last path as (x, y) pairs (None if none came)."""
    import zenoh
    conf = zenoh.Config()
    conf.insert_json5('mode', '"peer"')
    conf.insert_json5('connect/endpoints', json.dumps([endpoint]))
    conf.insert_json5('listen/endpoints', '[]')
    conf.insert_json5('scouting/multicast/enabled', 'false')
    request = json.dumps({'map_id': map_id, 'start': {'x': START[0], 'y': START[1], 'theta': 0.0},
                          'goal': {'x': GOAL[0], 'y': GOAL[1], 'theta': 0.0}, 'planner': 'astar',
                          'track': False}).encode()
    times, path = [], None
    with zenoh.open(conf) as session:
        for k in range(rounds + 1):
            t = time.monotonic()
            got = None
            for reply in session.get(f'{prefix}/plan/rclpy-native', payload=request,
                                     encoding=zenoh.Encoding.APPLICATION_JSON, timeout=timeout):
                got = reply
                break
            dt = time.monotonic() - t
            if got is None or got.ok is None:
                print(f'native plan query: {"no reply" if got is None else got.err.payload.to_string()}', flush=True)
                break
            path = [(p['x'], p['y']) for p in json.loads(got.ok.payload.to_bytes())['path']]
            if k > 0:
                times.append(dt)
    return times, path


def check_path(path, grid, what):
    ps = [(p.pose.position.x, p.pose.position.y) for p in path.poses]
    check(path.header.frame_id == 'map' and all(p.header.frame_id == 'map' for p in path.poses),
          f'{what}: frame is map ({path.header.frame_id!r})')
    check(len(ps) >= 2, f'{what}: {len(ps)} poses')
    if ps:
        check(math.dist(ps[0], START) < 0.01, f'{what}: first pose {ps[0]} at the start {START}')
        check(math.dist(ps[-1], GOAL) < 0.3, f'{what}: last pose {tuple(round(v, 3) for v in ps[-1])} near the goal {GOAL}')
        bad = [p for p in ps if not is_free(p[0], p[1], grid)]
        check(not bad, f'{what}: every pose in a free cell ({len(bad)} not)')
        check(max(y for _, y in ps) >= 2.5, f'{what}: goes through the gap above the wall')
    return ps


def finish(node):
    node.destroy_node()
    rclpy.try_shutdown()
    print(f'{"PASS" if not failures else "FAIL"}: {len(failures)} failed check(s)', flush=True)
    return 0 if not failures else 1


if __name__ == '__main__':
    sys.exit(main())
