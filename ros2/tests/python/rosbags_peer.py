#!/usr/bin/env python3
"""An independent ROS 2 peer of the nomopp ROS 2 front, over rmw_zenoh's key conventions.

Built from PyPI only (`rosbags` for the ROS 2 Jazzy types, their CDR and RIHS01 hashes;
`eclipse-zenoh==1.10.2` for the network), it plays a ROS 2 node:
1. checks the front's type-hash constants (ros2/src/naming.rs) against rosbags'
   `hash_rihs01` of the Jazzy typestore (nav2 and action types generated in ros_types.py);
2. waits for the front's rmw_zenoh liveliness tokens;
3. publishes `/map` transient local (an advanced publisher with a cache, as rmw_zenoh
   does), then waits until the front has installed it on `{prefix}/maps/{map_id}`;
4. calls the action `compute_path_to_pose` (send_goal, then get_result), decodes the
   nav_msgs/Path with rosbags and checks it; checks the `/plan` topic, a goal in a wall
   (GOAL_OCCUPIED), an unknown planner (INVALID_PLANNER) and a garbage request (refused).
Exit status 0 when every check passed, 1 otherwise.
"""
import argparse
import queue
import re
import struct
import sys
import time

import numpy as np
import zenoh
import zenoh.ext

from ros_types import typestore

STEP_S = 30.0

# The constants of ros2/src/naming.rs's `type_hash` module, by ROS type.
CONSTANTS = {
    'OCCUPANCY_GRID': 'nav_msgs/msg/OccupancyGrid',
    'PATH': 'nav_msgs/msg/Path',
    'COMPUTE_PATH_TO_POSE_SEND_GOAL': 'nav2_msgs/action/ComputePathToPose_SendGoal',
    'COMPUTE_PATH_TO_POSE_GET_RESULT': 'nav2_msgs/action/ComputePathToPose_GetResult',
    'COMPUTE_PATH_TO_POSE_FEEDBACK_MESSAGE': 'nav2_msgs/action/ComputePathToPose_FeedbackMessage',
    'CANCEL_GOAL': 'action_msgs/srv/CancelGoal',
    'GOAL_STATUS_ARRAY': 'action_msgs/msg/GoalStatusArray',
}
DDS = {
    'nav_msgs/msg/OccupancyGrid': 'nav_msgs::msg::dds_::OccupancyGrid_',
    'nav_msgs/msg/Path': 'nav_msgs::msg::dds_::Path_',
    'nav2_msgs/action/ComputePathToPose_SendGoal': 'nav2_msgs::action::dds_::ComputePathToPose_SendGoal_',
    'nav2_msgs/action/ComputePathToPose_GetResult': 'nav2_msgs::action::dds_::ComputePathToPose_GetResult_',
}
STATUS_SUCCEEDED, STATUS_ABORTED = 4, 6
NONE, INVALID_PLANNER, GOAL_OCCUPIED = 0, 201, 206

failures = []


def check(ok, what):
    print(('ok   ' if ok else 'FAIL ') + what, flush=True)
    if not ok:
        failures.append(what)
    return ok


def rust_constants(path):
    text = open(path, encoding='utf-8').read()
    module = text.split('pub mod type_hash {', 1)[1].split('\n}', 1)[0]
    return dict(re.findall(r'pub const (\w+): &str = "(RIHS01_[0-9a-f]{64})"', module))


class Node:
    """A ROS node's zenoh side: keys, attachments, service calls."""

    def __init__(self, session, ts, domain):
        self.session, self.ts, self.domain = session, ts, domain
        self.seq = 0
        self.gid = bytes(range(16))

    def key(self, name, ros_type):
        return f'{self.domain}/{name.strip("/")}/{DDS[ros_type]}/{self.ts.hash_rihs01(ros_type)}'

    def attachment(self):
        # rmw_zenoh's attachment in zenoh-ext's layout, written by hand (an independent
        # check of the front's): i64 sequence number, i64 timestamp ns, LEB128 16, 16 bytes.
        self.seq += 1
        return struct.pack('<qqB', self.seq, time.time_ns(), 16) + self.gid

    def call_raw(self, key, payload):
        replies = list(self.session.get(key, payload=payload, attachment=self.attachment(),
                                        target=zenoh.QueryTarget.ALL_COMPLETE, timeout=20.0))
        if not replies:
            return None, 'no reply'
        reply = replies[0]
        if reply.ok is None:
            return None, reply.err.payload.to_bytes().decode('utf-8', 'replace')
        att = reply.ok.attachment.to_bytes() if reply.ok.attachment is not None else b''
        seq, = struct.unpack('<q', att[:8]) if len(att) == 33 else (None,)
        check(seq == self.seq and att[17:] == self.gid, 'the reply echoes our sequence number and GID')
        return reply.ok.payload.to_bytes(), None

    def call(self, key, msg, req_type, resp_type):
        raw, err = self.call_raw(key, bytes(self.ts.serialize_cdr(msg, req_type)))
        if raw is None:
            raise RuntimeError(f'call on {key}: {err}')
        return self.ts.deserialize_cdr(raw, resp_type)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--connect', required=True, help='zenoh endpoint of the service, e.g. tcp/127.0.0.1:7447')
    ap.add_argument('--prefix', default='nomopp')
    ap.add_argument('--map-id', default='ros')
    ap.add_argument('--domain', type=int, default=0)
    ap.add_argument('--naming-rs', required=True, help='path of ros2/src/naming.rs')
    args = ap.parse_args()

    ts = typestore()
    T = ts.types
    # 1. Type hashes: ours against rosbags', and the service hashing against an official value.
    check(ts.hash_rihs01('example_interfaces/srv/AddTwoInts')
          == 'RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a',
          'service hashing reproduces the official AddTwoInts hash')
    ours = rust_constants(args.naming_rs)
    for const, ros_type in CONSTANTS.items():
        check(ours.get(const) == ts.hash_rihs01(ros_type), f'type hash {const} == hash_rihs01({ros_type})')

    conf = zenoh.Config()
    conf.insert_json5('mode', '"peer"')
    conf.insert_json5('connect/endpoints', f'["{args.connect}"]')
    conf.insert_json5('listen/endpoints', '[]')
    conf.insert_json5('scouting/multicast/enabled', 'false')
    conf.insert_json5('connect/timeout_ms', '-1')  # the service may still be starting
    with zenoh.open(conf) as session:
        node = Node(session, ts, args.domain)
        send_goal = node.key('/compute_path_to_pose/_action/send_goal', 'nav2_msgs/action/ComputePathToPose_SendGoal')
        get_result = node.key('/compute_path_to_pose/_action/get_result', 'nav2_msgs/action/ComputePathToPose_GetResult')
        map_key = node.key('/map', 'nav_msgs/msg/OccupancyGrid')
        plan_key = node.key('/plan', 'nav_msgs/msg/Path')

        # 2. The front's liveliness tokens (the graph `ros2 node list` would read).
        tokens = queue.Queue()
        lv = session.liveliness().declare_subscriber(f'@ros2_lv/{args.domain}/**', lambda s: tokens.put(str(s.key_expr)), history=True)
        wanted = {'NN': '/NN/%/%/nomopp_planner', 'SS': '/SS/%/%/nomopp_planner/%compute_path_to_pose%_action%send_goal/',
                  'MS': '/MS/%/%/nomopp_planner/%map/nav_msgs::msg::dds_::OccupancyGrid_/', 'MP': '/MP/%/%/nomopp_planner/%plan/'}
        seen = set()
        deadline = time.monotonic() + STEP_S
        while len(seen) < len(wanted) and time.monotonic() < deadline:
            try:
                k = tokens.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            seen |= {name for name, part in wanted.items() if part in k}
        check(seen == set(wanted), f'liveliness tokens of the front seen: {sorted(seen)}')

        # 3. /map, transient local; the front installs it as a nomopp map.
        installed = queue.Queue()
        inst_sub = session.declare_subscriber(f'{args.prefix}/maps/{args.map_id}', lambda s: installed.put(s.payload.to_bytes()))
        w, h, res, ox, oy = 20, 10, 0.5, -2.0, -1.0
        cells = np.zeros(w * h, dtype=np.int8)
        for cy in range(7):
            cells[cy * w + 10] = 100  # a wall at x in [3, 3.5), open above y = 2.5
        Time, Header = T['builtin_interfaces/msg/Time'], T['std_msgs/msg/Header']
        Point, Quat = T['geometry_msgs/msg/Point'], T['geometry_msgs/msg/Quaternion']
        Pose, PoseStamped = T['geometry_msgs/msg/Pose'], T['geometry_msgs/msg/PoseStamped']
        grid = T['nav_msgs/msg/OccupancyGrid'](
            header=Header(stamp=Time(sec=1, nanosec=0), frame_id='map'),
            info=T['nav_msgs/msg/MapMetaData'](map_load_time=Time(sec=1, nanosec=0), resolution=res, width=w, height=h,
                                               origin=Pose(position=Point(x=ox, y=oy, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0))),
            data=cells)
        pub = zenoh.ext.declare_advanced_publisher(
            session, map_key, cache=zenoh.ext.CacheConfig(max_samples=1), publisher_detection=True,
            sample_miss_detection=zenoh.ext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=0.5))
        pub.put(bytes(ts.serialize_cdr(grid, 'nav_msgs/msg/OccupancyGrid')), attachment=node.attachment())
        try:
            got = installed.get(timeout=STEP_S)
            check(b'"width":20' in got, 'the front installed /map as the nomopp map')
        except queue.Empty:
            check(False, 'the front installed /map as the nomopp map')

        plans = queue.Queue()
        plan_sub = session.declare_subscriber(plan_key, lambda s: plans.put(s.payload.to_bytes()))

        def pose(x, y, yaw):
            return PoseStamped(header=Header(stamp=Time(sec=0, nanosec=0), frame_id='map'),
                               pose=Pose(position=Point(x=x, y=y, z=0.0),
                                         orientation=Quat(x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2))))

        def plan(gid_byte, goal, start, planner_id):
            uuid = T['unique_identifier_msgs/msg/UUID'](uuid=np.full(16, gid_byte, dtype=np.uint8))
            g = T['nav2_msgs/action/ComputePathToPose_Goal'](goal=goal, start=start, planner_id=planner_id, use_start=True)
            req = T['nav2_msgs/action/ComputePathToPose_SendGoal_Request'](goal_id=uuid, goal=g)
            resp = node.call(send_goal, req, 'nav2_msgs/action/ComputePathToPose_SendGoal_Request',
                             'nav2_msgs/action/ComputePathToPose_SendGoal_Response')
            check(resp.accepted, f'goal {gid_byte} accepted')
            req = T['nav2_msgs/action/ComputePathToPose_GetResult_Request'](goal_id=uuid)
            return node.call(get_result, req, 'nav2_msgs/action/ComputePathToPose_GetResult_Request',
                             'nav2_msgs/action/ComputePathToPose_GetResult_Response')

        # 4. A path around the wall.
        started = time.monotonic()
        r = plan(1, pose(6.0, 0.0, 0.0), pose(-1.0, 0.0, 0.0), 'astar')
        round_trip_ms = (time.monotonic() - started) * 1e3
        check(r.status == STATUS_SUCCEEDED and r.result.error_code == NONE, f'goal succeeded ({r.result.error_msg!r})')
        path = r.result.path
        check(path.header.frame_id == 'map', f'path frame is map ({path.header.frame_id!r})')
        xs = [p.pose.position.x for p in path.poses]
        ys = [p.pose.position.y for p in path.poses]
        check(len(xs) >= 2 and abs(xs[0] + 1.0) < 0.01 and abs(ys[0]) < 0.01, 'path starts at the start')
        check(len(xs) >= 2 and abs(xs[-1] - 6.0) <= 0.5 and abs(ys[-1]) <= 0.5, 'path ends at the goal')
        free = all(cells[int((y - oy) // res) * w + int((x - ox) // res)] < 65 for x, y in zip(xs, ys))
        check(free, 'every pose is in free space')
        check(max(ys, default=0) >= 2.5, 'the path goes through the gap above the wall')
        print(f'     {len(xs)} poses, planning_time {r.result.planning_time.sec}s {r.result.planning_time.nanosec}ns, '
              f'send_goal + get_result {round_trip_ms:.1f} ms')
        try:
            published = ts.deserialize_cdr(plans.get(timeout=STEP_S), 'nav_msgs/msg/Path')
            check(len(published.poses) == len(xs), 'the path is published on /plan')
        except queue.Empty:
            check(False, 'the path is published on /plan')

        # A goal in the wall, an unknown planner, garbage.
        r = plan(2, pose(3.2, 0.0, 0.0), pose(-1.0, 0.0, 0.0), '')
        check(r.status == STATUS_ABORTED and r.result.error_code == GOAL_OCCUPIED, f'goal in a wall: GOAL_OCCUPIED ({r.result.error_code})')
        r = plan(3, pose(6.0, 0.0, 0.0), pose(-1.0, 0.0, 0.0), 'navfn')
        check(r.result.error_code == INVALID_PLANNER, f'unknown planner: INVALID_PLANNER ({r.result.error_code})')
        raw, err = node.call_raw(send_goal, b'\x00\x01\x00\x00garbage')
        check(raw is None and err != 'no reply', f'garbage is refused with an error reply ({err!r})')
        r = plan(4, pose(6.0, 0.0, 0.0), pose(-1.0, 0.0, 0.0), 'hybrid_astar')
        check(r.status == STATUS_SUCCEEDED, f'the front still plans after the garbage (hybrid_astar: {r.result.error_msg!r})')

        del lv, inst_sub, plan_sub, pub
    print('PASS' if not failures else f'FAILED: {len(failures)} checks', flush=True)
    return 0 if not failures else 1


if __name__ == '__main__':
    sys.exit(main())
