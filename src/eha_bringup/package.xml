<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eha_bringup</name>
  <version>0.1.0</version>
  <description>Bringup, scenarios, in-process engine, MCAP recording, scoring, figures and replay for the EHA fault-tolerant control reference.</description>
  <maintainer email="eha-ftc@example.com">EHA FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>eha_common</exec_depend>
  <exec_depend>eha_analysis</exec_depend>
  <exec_depend>eha_plant</exec_depend>
  <exec_depend>eha_observers</exec_depend>
  <exec_depend>eha_controller</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
