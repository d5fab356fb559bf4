<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eha_plant</name>
  <version>0.1.0</version>
  <description>Simulated electro-hydraulic actuator (Phan and Ahn 2022, eq. 1-7) with lumped disturbances and an internal-leakage fault (eq. 5-6), as a numpy core and an rclpy node.</description>
  <maintainer email="eha-ftc@example.com">EHA FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>eha_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
