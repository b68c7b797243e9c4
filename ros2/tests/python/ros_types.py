"""ROS 2 Jazzy types for the peer: rosbags' Jazzy typestore plus the types it lacks.

rosbags ships messages only. The action and service types the front speaks are built
here from their definitions the way rosidl builds them:
- an action `pkg/action/A` gives `A_Goal`, `A_Result`, `A_Feedback` (from the .action
  text), `A_SendGoal_Request {goal_id, goal}`, `A_SendGoal_Response {accepted, stamp}`,
  `A_GetResult_Request {goal_id}`, `A_GetResult_Response {status, result}` and
  `A_FeedbackMessage {goal_id, feedback}`;
- a service `S` is hashed as rosidl's type description does: a structure with
  `request_message`, `response_message` and `event_message`, where `S_Event` is
  `{service_msgs/ServiceEventInfo info, S_Request[<=1] request, S_Response[<=1] response}`.
"""
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Nodetype

# nav2_msgs/action/ComputePathToPose.action, navigation2 jazzy branch.
COMPUTE_PATH_TO_POSE_ACTION = """\
#goal definition
geometry_msgs/PoseStamped goal
geometry_msgs/PoseStamped start
string planner_id
bool use_start # If false, use current robot pose as path start, if true, use start above instead
---
#result definition

# Error codes
# Note: The expected priority order of the errors should match the message order
uint16 NONE=0
uint16 UNKNOWN=200
uint16 INVALID_PLANNER=201
uint16 TF_ERROR=202
uint16 START_OUTSIDE_MAP=203
uint16 GOAL_OUTSIDE_MAP=204
uint16 START_OCCUPIED=205
uint16 GOAL_OCCUPIED=206
uint16 TIMEOUT=207
uint16 NO_VALID_PATH=208

nav_msgs/Path path
builtin_interfaces/Duration planning_time
uint16 error_code
string error_msg
---
#feedback definition
"""

# action_msgs/srv/CancelGoal.srv (rcl_interfaces, jazzy), comments dropped.
CANCEL_GOAL_SRV = """\
int8 ERROR_NONE=0
int8 ERROR_REJECTED=1
int8 ERROR_UNKNOWN_GOAL_ID=2
int8 ERROR_GOAL_TERMINATED=3
action_msgs/GoalInfo goal_info
---
int8 return_code
action_msgs/GoalInfo[] goals_canceling
"""

# example_interfaces/srv/AddTwoInts.srv: a service whose official hash is published in
# rmw_zenoh's documentation, to check the service hashing below.
ADD_TWO_INTS_SRV = """\
int64 a
int64 b
---
int64 sum
"""


def _service(name, request, response):
    """The message texts of service `name` (pkg/srv/S or pkg/action/A_SendGoal)."""
    pkg = name.split('/')[0]
    return {
        f'{name}_Request': request,
        f'{name}_Response': response,
        f'{name}_Event': (
            'service_msgs/ServiceEventInfo info\n'
            f'{name}_Request[<=1] request\n'
            f'{name}_Response[<=1] response\n'
        ),
        name: (
            f'{name}_Request request_message\n'
            f'{name}_Response response_message\n'
            f'{name}_Event event_message\n'
        ),
    }


def _action(name, text):
    goal, result, feedback = text.split('\n---\n')
    msgs = {f'{name}_Goal': goal, f'{name}_Result': result, f'{name}_Feedback': feedback}
    msgs.update(_service(f'{name}_SendGoal',
                         f'unique_identifier_msgs/UUID goal_id\n{name}_Goal goal\n',
                         'bool accepted\nbuiltin_interfaces/Time stamp\n'))
    msgs.update(_service(f'{name}_GetResult',
                         'unique_identifier_msgs/UUID goal_id\n',
                         f'int8 status\n{name}_Result result\n'))
    msgs[f'{name}_FeedbackMessage'] = f'unique_identifier_msgs/UUID goal_id\n{name}_Feedback feedback\n'
    return msgs


def typestore():
    """rosbags' Jazzy typestore with the nav2 action, CancelGoal and AddTwoInts added."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    texts = {}
    texts.update(_action('nav2_msgs/action/ComputePathToPose', COMPUTE_PATH_TO_POSE_ACTION))
    req, resp = CANCEL_GOAL_SRV.split('---\n')
    texts.update(_service('action_msgs/srv/CancelGoal', req, resp))
    req, resp = ADD_TWO_INTS_SRV.split('---\n')
    texts.update(_service('example_interfaces/srv/AddTwoInts', req, resp))
    types = {}
    for name, text in texts.items():
        types.update(get_types_from_msg(text, name))
    ts.register(_unmangle(types))
    _fix_service_event_info(ts)
    return ts


def _fix_service_event_info(ts):
    """Make `ServiceEventInfo.client_gid` a `uint8[16]`, as rosidl sees it.

    The .msg says `char[16] client_gid`; rosidl's msg-to-IDL step turns `char` into `uint8`,
    so the official type description (and every service hash, through `S_Event`) has a
    uint8 array, while rosbags keeps `char`. With this, `example_interfaces/srv/AddTwoInts`
    hashes to the official RIHS01_e118de6b... that rmw_zenoh's design document shows.
    """
    consts, fields = ts.fielddefs['service_msgs/msg/ServiceEventInfo']
    fixed = []
    for name, desc in fields:
        if name == 'client_gid':
            desc = (Nodetype.ARRAY, ((Nodetype.BASE, ('uint8', 0)), 16))
        fixed.append((name, desc))
    ts.fielddefs['service_msgs/msg/ServiceEventInfo'] = (consts, fixed)


def _fix_name(name):
    # rosbags files every parsed definition under `msg`: pkg/srv/S becomes pkg/srv/msg/S.
    return name.replace('/srv/msg/', '/srv/').replace('/action/msg/', '/action/')


def _unmangle(value):
    """`value` (a rosbags type dict or a part of one) with the srv/action names restored."""
    if isinstance(value, str):
        return _fix_name(value)
    if isinstance(value, dict):
        return {_unmangle(k): _unmangle(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return tuple(_unmangle(v) for v in value)
    if isinstance(value, list):
        return [_unmangle(v) for v in value]
    return value


# The hashes the front puts in its keys, by ROS type name.
HASHED = [
    'nav_msgs/msg/OccupancyGrid',
    'nav_msgs/msg/Path',
    'nav2_msgs/action/ComputePathToPose_SendGoal',
    'nav2_msgs/action/ComputePathToPose_GetResult',
    'nav2_msgs/action/ComputePathToPose_FeedbackMessage',
    'action_msgs/srv/CancelGoal',
    'action_msgs/msg/GoalStatusArray',
]

if __name__ == '__main__':
    ts = typestore()
    print('example_interfaces/srv/AddTwoInts', ts.hash_rihs01('example_interfaces/srv/AddTwoInts'))
    for t in HASHED:
        print(t, ts.hash_rihs01(t))
