<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr_robot_planner</name>
  <version>0.1.0</version>
  <description>Sech trajectory (eq. 4-7), cost k (eq. 8), differential-evolution, re-planning and direct planners, and the planner node pr_planner.</description>
  <maintainer email="pr-robot@example.invalid">pr_robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>pr_robot_msgs</exec_depend>
  <exec_depend>pr_robot_model</exec_depend>
  <exec_depend>pr_robot_runtime</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- CasADi + IPOPT (direct plans by collocation, issue 15); no Ubuntu package: the rosdep
       pip key, installed by make setup from requirements.txt (pinned in constraints.txt) -->
  <exec_depend>python3-casadi-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
