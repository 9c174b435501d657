cmake_minimum_required(VERSION 3.16)
project(pr_robot_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PlanOptions.msg"
  "msg/Plan.msg"
  "msg/ControllerStatus.msg"
  "msg/SimStatus.msg"
  "srv/PlanMove.srv"
  "srv/ResetState.srv"
  "action/MoveTo.action"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
