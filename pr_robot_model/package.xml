<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr_robot_model</name>
  <version>0.1.0</version>
  <description>The PR robot plant (eq. 1-3, 9-10, the one rk4_step) and the parameter schema of the one params file; installs config/ (pr_robot.yaml, cases.yaml). No ROS import.</description>
  <maintainer email="pr-robot@example.invalid">pr_robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
