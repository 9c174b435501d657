<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr_robot_bringup</name>
  <version>0.1.0</version>
  <description>The pr-robot command: simulate, sweep, plan, run, launch (the process graph and its per-run parameter files) and the bag verbs, with the run plots.</description>
  <maintainer email="pr-robot@example.invalid">pr_robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>pr_robot_msgs</exec_depend>
  <exec_depend>pr_robot_model</exec_depend>
  <exec_depend>pr_robot_runtime</exec_depend>
  <exec_depend>pr_robot_sim</exec_depend>
  <exec_depend>pr_robot_planner</exec_depend>
  <exec_depend>pr_robot_control</exec_depend>
  <exec_depend>pr_robot_bag</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
