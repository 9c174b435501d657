<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr_robot_control</name>
  <version>0.1.0</version>
  <description>Two-stage controller (eq. 13, 19, 21): laws, stage machine, correction, the offline closed loop and the controller node pr_controller with its MoveTo action.</description>
  <maintainer email="pr-robot@example.invalid">pr_robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>pr_robot_msgs</exec_depend>
  <exec_depend>pr_robot_model</exec_depend>
  <exec_depend>pr_robot_runtime</exec_depend>
  <exec_depend>pr_robot_planner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
