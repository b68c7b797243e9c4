# nav2_msgs reduced to the one action nomopp's front serves (ComputePathToPose, Jazzy),
# generated with the rosidl of the ros-jazzy-* PyPI wheels (ros2/tests/bridge/run.sh).
cmake_minimum_required(VERSION 3.14)
project(nav2_msgs)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "action/ComputePathToPose.action"
  DEPENDENCIES builtin_interfaces geometry_msgs nav_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
